//! Shared test code: a checker for the subset of JSON Schema that the
//! channels' schemas use, and sample inputs.

#![allow(dead_code)]

use serde_json::Value;
use uam_foxglove::{Channel, Out, channels};

/// Keywords the checker understands; a schema with any other keyword fails
/// the check, so that a schema update cannot slip past it.
const KNOWN: &[&str] = &[
    "type",
    "properties",
    "required",
    "items",
    "minimum",
    "maximum",
    "minItems",
    "maxItems",
    "oneOf",
    "const",
    "title",
    "description",
    "$comment",
    "$schema",
    "contentEncoding",
];

/// Checks `v` against `schema`. Strict: a property that the schema does
/// not list is an error too (Foxglove would ignore it, but here it is a
/// misspelt field).
pub fn check(v: &Value, schema: &Value, path: &str) -> Result<(), String> {
    let s = schema
        .as_object()
        .ok_or_else(|| format!("{path}: schema is not an object"))?;
    for k in s.keys() {
        if !KNOWN.contains(&k.as_str()) {
            return Err(format!("{path}: schema keyword {k} not supported"));
        }
    }
    if let Some(t) = s.get("type").and_then(Value::as_str) {
        let ok = match t {
            "object" => v.is_object(),
            "array" => v.is_array(),
            "string" => v.is_string(),
            "boolean" => v.is_boolean(),
            "number" => v.is_number(),
            "integer" => v.is_u64() || v.is_i64(),
            other => return Err(format!("{path}: type {other} not supported")),
        };
        if !ok {
            return Err(format!("{path}: {v} is not of type {t}"));
        }
    }
    if let Some(c) = s.get("const")
        && c != v
    {
        return Err(format!("{path}: {v} is not {c}"));
    }
    if let Some(min) = s.get("minimum").and_then(Value::as_f64) {
        let x = v.as_f64().ok_or_else(|| format!("{path}: not a number"))?;
        if x < min {
            return Err(format!("{path}: {x} below minimum {min}"));
        }
    }
    if let Some(max) = s.get("maximum").and_then(Value::as_f64) {
        let x = v.as_f64().ok_or_else(|| format!("{path}: not a number"))?;
        if x > max {
            return Err(format!("{path}: {x} above maximum {max}"));
        }
    }
    if let Some(options) = s.get("oneOf").and_then(Value::as_array) {
        let n = options.iter().filter(|o| check(v, o, path).is_ok()).count();
        if n != 1 {
            return Err(format!("{path}: {v} matches {n} of oneOf"));
        }
    }
    if let Some(obj) = v.as_object() {
        if let Some(req) = s.get("required").and_then(Value::as_array) {
            for r in req {
                let r = r.as_str().ok_or("required holds a non-string")?;
                if !obj.contains_key(r) {
                    return Err(format!("{path}: missing required {r}"));
                }
            }
        }
        let props = s.get("properties").and_then(Value::as_object);
        for (k, x) in obj {
            match props.and_then(|p| p.get(k)) {
                Some(ps) => check(x, ps, &format!("{path}.{k}"))?,
                None => return Err(format!("{path}: property {k} not in the schema")),
            }
        }
    }
    if let Some(a) = v.as_array() {
        if let Some(n) = s.get("minItems").and_then(Value::as_u64)
            && (a.len() as u64) < n
        {
            return Err(format!("{path}: fewer than {n} items"));
        }
        if let Some(n) = s.get("maxItems").and_then(Value::as_u64)
            && (a.len() as u64) > n
        {
            return Err(format!("{path}: more than {n} items"));
        }
        if let Some(items) = s.get("items") {
            for (i, x) in a.iter().enumerate() {
                check(x, items, &format!("{path}[{i}]"))?;
            }
        }
    }
    Ok(())
}

/// The channel of `topic`.
pub fn channel(topic: &str) -> Channel {
    channels()
        .into_iter()
        .find(|c| c.topic == topic)
        .unwrap_or_else(|| panic!("no channel {topic}"))
}

/// Parses an output and checks it against its channel's schema; panics
/// with the reason otherwise.
pub fn validate(o: &Out) -> Value {
    let text = std::str::from_utf8(&o.json).expect("UTF-8");
    let v: Value = serde_json::from_str(text)
        .unwrap_or_else(|e| panic!("{}: invalid JSON {e}: {text}", o.topic));
    let schema: Value = serde_json::from_str(&channel(o.topic).schema).unwrap();
    if let Err(e) = check(&v, &schema, o.topic) {
        panic!("{e}\n{text}");
    }
    v
}

/// The outputs on `topic`, parsed and checked.
pub fn on(out: &[Out], topic: &str) -> Vec<Value> {
    out.iter()
        .filter(|o| o.topic == topic)
        .map(validate)
        .collect()
}
