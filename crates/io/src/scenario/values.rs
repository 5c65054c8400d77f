//! Parsing JSON/TOML text into a JSON object, and typed, validated reads of its values.

use std::path::Path;

use serde_json::{Map, Number, Value};

use crate::IoError;

/// The scenario file being read, for error messages.
pub(super) struct Cx<'a> {
    pub(super) path: &'a Path,
}

impl Cx<'_> {
    /// An [`IoError::ScenarioKey`] for `key`.
    pub(super) fn err(&self, key: &str, reason: impl Into<String>) -> IoError {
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

    pub(super) fn required(&self, key: &str, value: Option<Value>) -> Result<Value, IoError> {
        value.ok_or_else(|| self.err(key, "missing (required)"))
    }

    pub(super) fn non_empty_string(&self, key: &str, value: &Value) -> Result<String, IoError> {
        match value {
            Value::String(s) if s.is_empty() => Err(self.err(key, "must not be empty")),
            Value::String(s) => Ok(s.clone()),
            other => Err(self.err(key, format!("expected a string, found {}", describe(other)))),
        }
    }

    /// A string that is one of `choices`.
    pub(super) fn one_of(
        &self,
        key: &str,
        value: &Value,
        choices: [&str; 2],
    ) -> Result<String, IoError> {
        let a = self.non_empty_string(key, value)?;
        if choices.contains(&a.as_str()) {
            Ok(a)
        } else {
            Err(self.err(
                key,
                format!(
                    "expected \"{}\" or \"{}\", found {a:?}",
                    choices[0], choices[1]
                ),
            ))
        }
    }

    pub(super) fn boolean(&self, key: &str, value: &Value) -> Result<bool, IoError> {
        value.as_bool().ok_or_else(|| {
            self.err(
                key,
                format!("expected true or false, found {}", describe(value)),
            )
        })
    }

    /// A finite number (JSON numbers always are; TOML's `nan`/`inf` are rejected earlier).
    pub(super) fn number(&self, key: &str, value: &Value) -> Result<f64, IoError> {
        match value.as_f64() {
            Some(x) if x.is_finite() => Ok(x),
            Some(x) => Err(self.err(key, format!("must be a finite number, found {x}"))),
            None => Err(self.err(key, format!("expected a number, found {}", describe(value)))),
        }
    }

    pub(super) fn positive(&self, key: &str, value: &Value) -> Result<f64, IoError> {
        let x = self.number(key, value)?;
        if x > 0.0 {
            Ok(x)
        } else {
            Err(self.err(key, format!("must be greater than 0, found {x}")))
        }
    }

    pub(super) fn non_negative(&self, key: &str, value: &Value) -> Result<f64, IoError> {
        let x = self.number(key, value)?;
        if x >= 0.0 {
            Ok(x)
        } else {
            Err(self.err(key, format!("must not be negative, found {x}")))
        }
    }

    /// A non-negative integer; integral floats such as `4000.0` are accepted.
    pub(super) fn integer(&self, key: &str, value: &Value) -> Result<u64, IoError> {
        if let Some(n) = value.as_u64() {
            return Ok(n);
        }
        if let Some(n) = value.as_i64() {
            return Err(self.err(key, format!("must not be negative, found {n}")));
        }
        match value.as_f64() {
            // 2^64 is exactly representable; anything below it that is integral fits.
            Some(x) if x.fract() == 0.0 && (0.0..18_446_744_073_709_551_616.0).contains(&x) => {
                Ok(x as u64)
            }
            Some(x) if x < 0.0 => Err(self.err(key, format!("must not be negative, found {x}"))),
            _ => Err(self.err(
                key,
                format!("expected an integer, found {}", describe(value)),
            )),
        }
    }

    /// An integer ≥ `min` that fits a `usize`.
    pub(super) fn count_at_least(
        &self,
        key: &str,
        value: &Value,
        min: u64,
    ) -> Result<usize, IoError> {
        let n = self.integer(key, value)?;
        if n < min {
            return Err(self.err(key, format!("must be at least {min}, found {n}")));
        }
        usize::try_from(n).map_err(|_| self.err(key, format!("too large: {n}")))
    }

    pub(super) fn array<'v>(&self, key: &str, value: &'v Value) -> Result<&'v [Value], IoError> {
        value
            .as_array()
            .map(Vec::as_slice)
            .ok_or_else(|| self.err(key, format!("expected an array, found {}", describe(value))))
    }

    fn numbers<const N: usize>(
        &self,
        key: &str,
        value: &Value,
        shape: &str,
    ) -> Result<[f64; N], IoError> {
        let list = match value.as_array() {
            Some(list) if list.len() == N => list,
            _ => return Err(self.err(key, format!("expected {shape}, found {}", describe(value)))),
        };
        let mut out = [0.0; N];
        for (i, v) in list.iter().enumerate() {
            out[i] = self.number(&format!("{key}[{i}]"), v)?;
        }
        Ok(out)
    }

    /// `[x, y]` with finite coordinates.
    pub(super) fn point(&self, key: &str, value: &Value) -> Result<[f64; 2], IoError> {
        self.numbers(key, value, "[x, y]")
    }

    /// `[x0, y0, x1, y1]` with finite values, `x1 > x0` and `y1 > y0`.
    pub(super) fn region(&self, key: &str, value: &Value) -> Result<[f64; 4], IoError> {
        let r = self.numbers(key, value, "[x0, y0, x1, y1]")?;
        let [x0, y0, x1, y1] = r;
        if x1 <= x0 {
            return Err(self.err(key, format!("x1 ({x1}) must be greater than x0 ({x0})")));
        }
        if y1 <= y0 {
            return Err(self.err(key, format!("y1 ({y1}) must be greater than y0 ({y0})")));
        }
        Ok(r)
    }

    /// A table (JSON object), returned as is.
    pub(super) fn table(&self, key: &str, value: Value) -> Result<Value, IoError> {
        if value.is_object() {
            Ok(value)
        } else {
            Err(self.err(key, format!("expected a table, found {}", describe(&value))))
        }
    }
}

/// A short description of a value for "expected ..., found ..." messages.
pub(super) fn describe(value: &Value) -> String {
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
