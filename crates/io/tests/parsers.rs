//! Property tests of the parsers: arbitrary bytes and structured-but-wrong values never
//! panic; every input gives an error or a result that satisfies the documented
//! invariants.
//!
//! The case count is proptest's default (256 per property) or `PROPTEST_CASES`; see
//! the README's "Limits and errors" for the long run.

use std::path::Path;

use proptest::prelude::*;
use serde_json::{Value, json};
use swarmsteer_io::{
    LoadOptions, ScenarioFormat, Spawn, parse_csv_map, parse_plan, parse_scenario, write_plan,
};

fn lossy(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// Cells, separators and noise that a CSV map might hold.
fn csv_token() -> impl Strategy<Value = &'static str> {
    prop::sample::select(vec![
        "0", "1", "0", "1", "0", "1", ",", ",", ";", " ", "\t", "\n", "\n", "\r\n", "#", "2", "01",
        "-1", "", "\u{feff}", "é", "1.0", ",,",
    ])
}

/// Values of every JSON kind, including the wrong ones.
fn json_value() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<i64>().prop_map(Value::from),
        any::<u64>().prop_map(Value::from),
        prop::num::f64::NORMAL.prop_map(Value::from),
        prop::sample::select(vec![
            0.0, -0.0, 0.5, -1.0, 1.0, 2.0, 1e300, -1e300, 255.0, 256.0
        ])
        .prop_map(Value::from),
        prop::sample::select(vec![
            "",
            "absorb",
            "continue",
            "slide",
            "grid",
            "m.png",
            "paper-rig",
            "hover",
        ])
        .prop_map(Value::from),
        any::<String>().prop_map(Value::String),
    ];
    leaf.prop_recursive(3, 24, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..5).prop_map(Value::Array),
            prop::collection::vec((scenario_key(), inner), 0..5)
                .prop_map(|kv| Value::Object(kv.into_iter().collect())),
        ]
    })
}

/// Keys a scenario knows, and some it does not.
fn scenario_key() -> impl Strategy<Value = String> {
    prop::sample::select(vec![
        "name",
        "map",
        "target",
        "target_radius",
        "spawn",
        "speed",
        "max_steps",
        "noise",
        "dt",
        "seed",
        "arrival",
        "directions",
        "motion",
        "threshold",
        "invert",
        "pixel_size_um",
        "field",
        "policy",
        "output",
        "preset",
        "robots",
        "actuator",
        "points",
        "regions",
        "count",
        "bogus",
    ])
    .prop_map(str::to_string)
}

/// A scenario object: a valid one with some keys replaced by arbitrary values.
fn scenario_object() -> impl Strategy<Value = Value> {
    let base = json!({
        "map": "m.png",
        "target": [10, 20],
        "max_steps": 100,
        "spawn": {"points": [[1, 2], [3, 4]]},
    });
    prop::collection::vec((scenario_key(), json_value()), 0..6).prop_map(move |changes| {
        let mut v = base.clone();
        for (k, value) in changes {
            if (k == "points" || k == "regions" || k == "count") && v["spawn"].is_object() {
                v["spawn"][k] = value;
            } else {
                v[k] = value;
            }
        }
        v
    })
}

/// TOML text for a JSON object: one `"key" = value` line per key, inline tables and
/// arrays (nulls, which TOML cannot say, are left out).
fn toml_of(v: &Value) -> Option<String> {
    fn inline(v: &Value) -> Option<String> {
        Some(match v {
            Value::Null => return None,
            Value::Bool(b) => b.to_string(),
            Value::Number(n) => n.to_string(),
            Value::String(s) => Value::String(s.clone()).to_string(),
            Value::Array(a) => format!(
                "[{}]",
                a.iter().filter_map(inline).collect::<Vec<_>>().join(", ")
            ),
            Value::Object(o) => format!(
                "{{{}}}",
                o.iter()
                    .filter_map(|(k, v)| Some(format!(
                        "{} = {}",
                        Value::from(k.as_str()),
                        inline(v)?
                    )))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        })
    }
    let obj = v.as_object()?;
    Some(
        obj.iter()
            .filter_map(|(k, v)| Some(format!("{} = {}\n", Value::from(k.as_str()), inline(v)?)))
            .collect(),
    )
}

/// The invariants of a scenario that parsed (see the module docs of the parser).
fn check_scenario(s: &swarmsteer_io::Scenario) {
    assert!(s.sim.max_steps >= 1);
    assert!(s.sim.speed.is_finite() && s.sim.speed > 0.0);
    assert!(s.dt.is_finite() && s.dt > 0.0);
    assert!(s.target.radius.is_finite() && s.target.radius >= 0.0);
    assert!(s.target.position.iter().all(|v| v.is_finite()));
    assert!(s.sim.noise.is_finite() && s.sim.noise >= 0.0);
    assert!(s.sim.directions.is_none_or(|n| (2..=3600).contains(&n)));
    // Every check the core makes was made.
    assert!(s.sim.validate().is_ok() && s.field.validate().is_ok());
    assert!(s.spawn.validate().is_ok() && s.target.validate().is_ok());
    assert!(s.robot_count() >= 1);
    match &s.spawn {
        Spawn::Points(p) => assert!(p.iter().flatten().all(|v| v.is_finite())),
        Spawn::Regions { regions, count, .. } => {
            assert!(*count >= 1 && !regions.is_empty());
            assert!(regions.iter().all(|r| r[2] > r[0] && r[3] > r[1]));
        }
    }
}

trait RobotCount {
    fn robot_count(&self) -> usize;
}

impl RobotCount for swarmsteer_io::Scenario {
    fn robot_count(&self) -> usize {
        self.spawn.robot_count()
    }
}

/// Plan rows: valid ones, and ones with one column made wrong.
fn plan_row() -> impl Strategy<Value = String> {
    let angle = -4.0f64..4.0;
    let junk = prop::sample::select(vec![
        "", "abc", "NaN", "inf", "-1", "1e999", "0.5", "2", "-0", "1,", " ", "0x1",
    ]);
    (angle, 0usize..4, junk, 0u8..3).prop_map(|(a, col, junk, kind)| {
        let mut cols = [
            "0".to_string(),
            a.to_string(),
            a.cos().to_string(),
            a.sin().to_string(),
        ];
        match kind {
            0 => {}
            1 => cols[col] = junk.to_string(),
            _ => {
                let c = &mut cols[col];
                let keep = c.len() / 2;
                c.truncate(keep);
            }
        }
        cols.join(",")
    })
}

proptest! {
    #![proptest_config(ProptestConfig {
        failure_persistence: Some(Box::new(
            proptest::test_runner::FileFailurePersistence::Direct("tests/parsers.proptest-regressions"),
        )),
        ..ProptestConfig::default()
    })]

    #[test]
    fn csv_maps_from_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..400), invert: bool) {
        let opts = LoadOptions { threshold: 128, invert };
        if let Ok(m) = parse_csv_map(&lossy(&bytes), "p.csv", &opts) {
            prop_assert!(m.width >= 1 && m.height >= 1);
            prop_assert_eq!(m.free.len(), m.width * m.height);
        }
    }

    #[test]
    fn csv_maps_from_structured_tokens(tokens in prop::collection::vec(csv_token(), 0..200)) {
        let text: String = tokens.concat();
        match parse_csv_map(&text, "p.csv", &LoadOptions::default()) {
            Ok(m) => {
                prop_assert_eq!(m.free.len(), m.width * m.height);
                // Every free cell is a `1` in the text.
                prop_assert!(m.free_count() <= text.matches('1').count());
            }
            Err(e) => prop_assert!(e.to_string().contains("p.csv")),
        }
    }

    #[test]
    fn json_scenarios_from_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        if let Ok(s) = parse_scenario(&lossy(&bytes), ScenarioFormat::Json, Path::new("s.json")) {
            check_scenario(&s);
        }
    }

    #[test]
    fn json_scenarios_with_wrong_values(v in scenario_object()) {
        match parse_scenario(&v.to_string(), ScenarioFormat::Json, Path::new("s.json")) {
            Ok(s) => check_scenario(&s),
            Err(e) => prop_assert!(e.to_string().contains("s.json"), "{}", e),
        }
    }

    #[test]
    fn toml_scenarios_from_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        if let Ok(s) = parse_scenario(&lossy(&bytes), ScenarioFormat::Toml, Path::new("s.toml")) {
            check_scenario(&s);
        }
    }

    #[test]
    fn toml_scenarios_with_wrong_values(v in scenario_object()) {
        if let Some(text) = toml_of(&v) {
            match parse_scenario(&text, ScenarioFormat::Toml, Path::new("s.toml")) {
                Ok(s) => check_scenario(&s),
                Err(e) => prop_assert!(e.to_string().contains("s.toml"), "{}", e),
            }
        }
    }

    #[test]
    fn plans_from_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..300)) {
        let text = format!("step,angle_rad,ux,uy\n{}", lossy(&bytes));
        if let Ok(plan) = parse_plan(&text, Path::new("p.csv")) {
            for [ux, uy] in plan {
                let n = ux.hypot(uy);
                prop_assert!(n == 0.0 || (n - 1.0).abs() <= 1e-6);
            }
        }
    }

    #[test]
    fn plans_with_wrong_columns(rows in prop::collection::vec(plan_row(), 1..12)) {
        // Number the rows as a writer would; wrong columns stay wrong.
        let body: String = rows
            .iter()
            .enumerate()
            .map(|(i, r)| match r.split_once(',') {
                Some(("0", rest)) => format!("{i},{rest}\n"),
                _ => format!("{r}\n"),
            })
            .collect();
        let text = format!("step,angle_rad,ux,uy\n{body}");
        match parse_plan(&text, Path::new("p.csv")) {
            Ok(plan) => {
                prop_assert_eq!(plan.len(), rows.len());
                for [ux, uy] in plan {
                    let n = ux.hypot(uy);
                    prop_assert!(n == 0.0 || (n - 1.0).abs() <= 1e-6);
                }
            }
            Err(e) => prop_assert!(e.to_string().starts_with("plan 'p.csv'"), "{}", e),
        }
    }

    #[test]
    fn written_plans_read_back_exactly(angles in prop::collection::vec(-10.0f64..10.0, 1..40)) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("plan.csv");
        let plan: Vec<[f64; 2]> = angles.iter().map(|a| [a.cos(), a.sin()]).collect();
        write_plan(&path, &plan).unwrap();
        prop_assert_eq!(swarmsteer_io::read_plan(&path).unwrap(), plan);
    }
}
