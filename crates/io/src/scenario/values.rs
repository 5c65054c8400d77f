//! Parsing JSON/TOML text into a JSON object, and typed, validated reads of its values.

use std::path::Path;

use serde_json::{Map, Number, Value};

use crate::IoError;

/// The scenario file being read, for error messages.
pub(crate) struct Cx<'a> {
    pub(crate) path: &'a Path,
}

impl Cx<'_> {
    /// An [`IoError::ScenarioKey`] for `key`.
    pub(crate) fn err(&self, key: &str, reason: impl Into<String>) -> IoError {
        IoError::ScenarioKey {
            path: self.path.to_path_buf(),
            key: key.to_string(),
            reason: reason.into(),
        }
    }

    fn syntax(&self, format: &'static str, line: usize, column: usize, message: String) -> IoError {
        IoError::ScenarioSyntax {
            path: self.path.to_path_buf(),
            format,
            line,
            column,
            message,
        }
    }
}

/// Deserializes `value` into `T`, naming the key of the first error as a dotted path
/// under `section` (`speed`, `spawn.points[3]`, `policy.window`). Integral floats
/// (`4000.0`) are accepted where an integer is expected.
pub(crate) fn typed<T: serde::de::DeserializeOwned>(
    cx: &Cx,
    section: &str,
    mut value: Value,
) -> Result<T, IoError> {
    integral_floats_to_integers(&mut value);
    serde_path_to_error::deserialize(value).map_err(|e| {
        let mut key = match e.path().to_string().as_str() {
            "." => String::new(),
            p => p.to_string(),
        };
        let message = e.inner().to_string();
        // A missing field is reported at its table; name the field itself.
        if let Some(field) = message
            .strip_prefix("missing field `")
            .and_then(|m| m.strip_suffix('`'))
        {
            key = join(&key, field);
            return cx.err(&join(section, &key), "missing (required)");
        }
        let key = join(section, &key);
        cx.err(if key.is_empty() { "(top level)" } else { &key }, message)
    })
}

fn join(a: &str, b: &str) -> String {
    match (a.is_empty(), b.is_empty()) {
        (true, _) => b.to_string(),
        (_, true) => a.to_string(),
        _ if b.starts_with('[') => format!("{a}{b}"),
        _ => format!("{a}.{b}"),
    }
}

/// Integral floats become integers (JSON has one number type; `max_steps = 4000.0` is
/// the integer 4000). Float fields accept integers, so nothing is lost.
fn integral_floats_to_integers(value: &mut Value) {
    match value {
        Value::Number(n) if n.is_f64() => {
            let x = n.as_f64().unwrap_or(f64::NAN);
            if x.fract() == 0.0 {
                // 2^64 and -2^63 are exactly representable; anything within fits.
                if (0.0..18_446_744_073_709_551_616.0).contains(&x) {
                    *value = Value::from(x as u64);
                } else if (-9_223_372_036_854_775_808.0..0.0).contains(&x) {
                    *value = Value::from(x as i64);
                }
            }
        }
        Value::Array(list) => list.iter_mut().for_each(integral_floats_to_integers),
        Value::Object(map) => map.values_mut().for_each(integral_floats_to_integers),
        _ => {}
    }
}

/// A short description of a value for "expected ..., found ..." messages.
pub(crate) fn describe(value: &Value) -> String {
    match value {
        Value::Null => "null".to_string(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => n.to_string(),
        Value::String(s) => format!("the string {s:?}"),
        Value::Array(a) => format!("an array of {} values", a.len()),
        Value::Object(_) => "a table".to_string(),
    }
}

/// Parses JSON text whose top level must be an object.
pub(super) fn parse_json(text: &str, cx: &Cx) -> Result<Map<String, Value>, IoError> {
    match serde_json::from_str::<Strict>(text).map(|s| s.0) {
        Ok(Value::Object(map)) => Ok(map),
        Ok(other) => Err(cx.syntax(
            "JSON",
            1,
            1,
            format!(
                "expected an object at the top level, found {}",
                describe(&other)
            ),
        )),
        Err(e) => {
            let full = e.to_string();
            let suffix = format!(" at line {} column {}", e.line(), e.column());
            let message = full.strip_suffix(&suffix).unwrap_or(&full).to_string();
            Err(cx.syntax("JSON", e.line(), e.column().max(1), message))
        }
    }
}

/// Parses TOML text and converts it to a JSON object; non-finite floats are errors naming
/// their key.
pub(super) fn parse_toml(text: &str, cx: &Cx) -> Result<Map<String, Value>, IoError> {
    let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        let (line, column) = line_column(text, e.span().map_or(0, |s| s.start));
        cx.syntax("TOML", line, column, e.message().trim().to_string())
    })?;
    table_to_json(cx, "", table)
}

fn table_to_json(cx: &Cx, prefix: &str, table: toml::Table) -> Result<Map<String, Value>, IoError> {
    let mut out = Map::new();
    for (k, v) in table {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        out.insert(k, toml_to_json(cx, &key, v)?);
    }
    Ok(out)
}

fn toml_to_json(cx: &Cx, key: &str, value: toml::Value) -> Result<Value, IoError> {
    Ok(match value {
        toml::Value::String(s) => Value::String(s),
        toml::Value::Integer(i) => Value::from(i),
        toml::Value::Float(x) => Number::from_f64(x)
            .map(Value::Number)
            .ok_or_else(|| cx.err(key, format!("must be a finite number, found {x}")))?,
        toml::Value::Boolean(b) => Value::Bool(b),
        toml::Value::Datetime(d) => Value::String(d.to_string()),
        toml::Value::Array(list) => Value::Array(
            list.into_iter()
                .enumerate()
                .map(|(i, v)| toml_to_json(cx, &format!("{key}[{i}]"), v))
                .collect::<Result<_, _>>()?,
        ),
        toml::Value::Table(t) => Value::Object(table_to_json(cx, key, t)?),
    })
}

/// 1-based line and character column of byte `offset` in `text`.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().unwrap_or("").chars().count() + 1;
    (line, column)
}

/// A JSON value whose objects have no duplicate keys (serde_json keeps the last one;
/// a scenario that says two things about one key is an error instead).
struct Strict(Value);

impl<'de> serde::Deserialize<'de> for Strict {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(StrictVisitor).map(Strict)
    }
}

struct StrictVisitor;

impl<'de> serde::de::Visitor<'de> for StrictVisitor {
    type Value = Value;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_bool<E>(self, v: bool) -> Result<Value, E> {
        Ok(Value::Bool(v))
    }
    fn visit_i64<E>(self, v: i64) -> Result<Value, E> {
        Ok(Value::from(v))
    }
    fn visit_u64<E>(self, v: u64) -> Result<Value, E> {
        Ok(Value::from(v))
    }
    fn visit_f64<E>(self, v: f64) -> Result<Value, E> {
        Ok(Number::from_f64(v).map_or(Value::Null, Value::Number))
    }
    fn visit_str<E>(self, v: &str) -> Result<Value, E> {
        Ok(Value::String(v.to_string()))
    }
    fn visit_string<E>(self, v: String) -> Result<Value, E> {
        Ok(Value::String(v))
    }
    fn visit_unit<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }
    fn visit_none<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }
    fn visit_some<D: serde::Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
        serde::Deserialize::deserialize(d).map(|s: Strict| s.0)
    }
    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
        let mut out = Vec::new();
        while let Some(Strict(v)) = seq.next_element()? {
            out.push(v);
        }
        Ok(Value::Array(out))
    }
    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
        let mut out = Map::new();
        while let Some(key) = map.next_key::<String>()? {
            if out.contains_key(&key) {
                return Err(serde::de::Error::custom(format_args!(
                    "duplicate key '{key}'"
                )));
            }
            let Strict(v) = map.next_value()?;
            out.insert(key, v);
        }
        Ok(Value::Object(out))
    }
}
