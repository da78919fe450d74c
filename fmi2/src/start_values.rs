//! Start values from the FMU's resources folder: a calibrated FMU without a
//! rebuilt binary.
//!
//! `tvharness export-fmu` writes an FMU whose `modelDescription.xml` carries
//! calibrated start values (and so a GUID of its own) next to the unchanged
//! binary, and `resources/start_values.toml`:
//!
//! ```toml
//! format = "tvharness-start-values/1"
//! guid = "{...}"        # the GUID of the calibrated modelDescription.xml
//! base_guid = "{...}"   # the GUID this binary was built with
//!
//! [start_values]
//! mu_y = 0.61
//! lateral_law = 1
//! ```
//!
//! At `fmi2Instantiate` the layer reads this file from `fmuResourceLocation`
//! ([`load`]). Without the file the importer's `fmuGUID` must be the binary's
//! own GUID (as before); with it, it must be the file's `guid`, the file's
//! `base_guid` must be the binary's, and every value must name a parameter of
//! the binary's variable table, have its type and lie within its declared
//! range. Anything else refuses the instantiation with a message naming the
//! file, the line and what is wrong: a calibrated FMU never runs with the
//! wrong start values.
//!
//! **The GUID covers the values.** A calibrated FMU's GUID is
//! [`values_guid`]: a UUID v5, in a namespace derived from the binary's own
//! GUID, of the canonical text of its start values ([`canonical`]: sorted by
//! name, each value's exact bits). The binary recomputes it from the values it
//! read and compares it with the file's `guid` (and so, in `fmi2Instantiate`,
//! with the importer's `fmuGUID`): a value edited or truncated after the export
//! (`mu_y = 0.61` made `0.7`, `r = 0.165` cut to `r = 0.1`) is refused, naming
//! the file, in Co-Simulation and Model Exchange alike. The values become the instance's start values: they
//! are set after the model's own defaults at instantiation and again at
//! `fmi2Reset`, and `fmi2GetReal` returns them before any set-up call.
//!
//! The file is a subset of TOML (so the harness reads it with `tomllib`):
//! `key = value` lines with a number, `true`/`false` or a "string" without
//! escapes, `#` comments, the one table `[start_values]`. It is parsed here by
//! hand (no TOML crate in the binary) and limited to [`MAX_BYTES`].

use crate::model::Model;
use fmi2_description::{check_set, Causality, Kind, Value, Variable};
use std::path::Path;
use uuid::Uuid;

/// The file's name in the resources folder.
pub const FILE_NAME: &str = "start_values.toml";
/// Its `format` line.
pub const FORMAT: &str = "tvharness-start-values/1";
/// Larger files are refused (a table of a few hundred values is a few kB).
pub const MAX_BYTES: u64 = 1 << 20;

/// The checked content of a start-value file.
#[derive(Debug, Clone, PartialEq)]
pub struct StartValues {
    /// The GUID of the modelDescription.xml these values belong to.
    pub guid: String,
    pub values: Vec<(&'static Variable, Value)>,
}

/// The start values in `resource_dir`, `Ok(None)` when there is no such file;
/// `Err` (the message names the line) when there is one that is not right for
/// this binary.
pub fn load<M: Model>(resource_dir: &Path) -> Result<Option<StartValues>, String> {
    load_for::<M>(resource_dir, M::GUID)
}

/// [`load`] for a binary whose own identity is `own_id` instead of
/// `M::GUID` (the FMI 3.0 layer: its instantiation token): the file's
/// `base_guid` must be `own_id`, its `guid` another.
pub fn load_for<M: Model>(resource_dir: &Path, own_id: &str) -> Result<Option<StartValues>, String> {
    let path = resource_dir.join(FILE_NAME);
    let meta = match std::fs::metadata(&path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("cannot read it: {e}")),
    };
    if !meta.is_file() {
        return Err("is not a file".into());
    }
    if meta.len() > MAX_BYTES {
        return Err(format!("is {} bytes long, more than the {MAX_BYTES} a start-value file may have", meta.len()));
    }
    let bytes = std::fs::read(&path).map_err(|e| format!("cannot read it: {e}"))?;
    let text = std::str::from_utf8(&bytes).map_err(|e| format!("is not UTF-8 text ({e})"))?;
    parse_for::<M>(text, own_id).map(Some)
}

/// A raw value as written.
#[derive(Debug, Clone, PartialEq)]
enum Raw {
    Str(String),
    Bool(bool),
    Int(i64),
    Num(f64),
}

fn parse_value(s: &str) -> Result<Raw, String> {
    let s = s.trim();
    if let Some(rest) = s.strip_prefix('"') {
        let Some(end) = rest.find('"') else {
            return Err("a string without its closing quote".into());
        };
        let (body, tail) = (&rest[..end], rest[end + 1..].trim());
        if body.contains('\\') {
            return Err("escapes in strings are not supported here".into());
        }
        if !(tail.is_empty() || tail.starts_with('#')) {
            return Err(format!("unexpected text after the string: {tail:?}"));
        }
        return Ok(Raw::Str(body.to_string()));
    }
    let token = s.split('#').next().unwrap_or("").trim();
    match token {
        "" => Err("a key without a value".into()),
        "true" => Ok(Raw::Bool(true)),
        "false" => Ok(Raw::Bool(false)),
        t => {
            let digits = t.strip_prefix(['+', '-']).unwrap_or(t);
            if !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()) {
                return t.parse::<i64>().map(Raw::Int).map_err(|e| format!("{t:?}: {e}"));
            }
            // a decimal number: digits, one '.', an exponent; no inf/nan, no underscores
            let ok = t.bytes().all(|b| b.is_ascii_digit() || matches!(b, b'.' | b'e' | b'E' | b'+' | b'-'))
                && t.bytes().any(|b| b.is_ascii_digit());
            match (ok, t.parse::<f64>()) {
                (true, Ok(x)) if x.is_finite() => Ok(Raw::Num(x)),
                _ => Err(format!("{t:?} is not a number, true/false or a \"string\"")),
            }
        }
    }
}

fn is_key(k: &str) -> bool {
    !k.is_empty() && k.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

/// Parse and check a start-value file for model `M` (see the module doc).
pub fn parse<M: Model>(text: &str) -> Result<StartValues, String> {
    parse_for::<M>(text, M::GUID)
}

/// [`parse`] against `own_id`, the identity of the binary reading the file
/// (see [`load_for`]).
pub fn parse_for<M: Model>(text: &str, own_id: &str) -> Result<StartValues, String> {
    let (mut format, mut guid, mut base_guid) = (None, None, None);
    let mut in_table = false;
    let mut seen_table = false;
    let mut values: Vec<(&'static Variable, Value)> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        let err = |msg: String| format!("line {n}: {msg}");
        let l = line.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        if l.starts_with('[') {
            let head = l.split('#').next().unwrap_or("").trim();
            if head != "[start_values]" {
                return Err(err(format!("unknown table {head}: the only table is [start_values]")));
            }
            if seen_table {
                return Err(err("[start_values] given twice".into()));
            }
            in_table = true;
            seen_table = true;
            continue;
        }
        let Some((k, v)) = l.split_once('=') else {
            return Err(err(format!("expected key = value, got {l:?}")));
        };
        let key = k.trim();
        if !is_key(key) {
            return Err(err(format!("{key:?} is not a plain key (letters, digits, _ and -)")));
        }
        let raw = parse_value(v).map_err(&err)?;
        if !in_table {
            let slot = match key {
                "format" => &mut format,
                "guid" => &mut guid,
                "base_guid" => &mut base_guid,
                _ => return Err(err(format!("unknown key {key:?} before [start_values] (known: format, guid, base_guid)"))),
            };
            let Raw::Str(s) = raw else {
                return Err(err(format!("{key} must be a \"string\"")));
            };
            if slot.is_some() {
                return Err(err(format!("{key} given twice")));
            }
            *slot = Some(s);
            continue;
        }
        let var = M::INFO
            .variables
            .iter()
            .find(|v| v.name == key)
            .ok_or_else(|| err(format!("this binary has no variable {key:?}")))?;
        if var.causality != Causality::Parameter {
            return Err(err(format!("{key} is not a parameter ({:?}): only parameters have start values here", var.causality)));
        }
        if values.iter().any(|(v, _)| v.name == key) {
            return Err(err(format!("{key} given twice")));
        }
        let value = match (var.kind, raw) {
            (Kind::Real { .. }, Raw::Num(x)) => Value::Real(x),
            (Kind::Real { .. }, Raw::Int(x)) => Value::Real(x as f64),
            (Kind::Integer { .. }, Raw::Int(x)) => {
                Value::Integer(i32::try_from(x).map_err(|_| err(format!("{key} = {x} does not fit an Integer")))?)
            }
            (Kind::Boolean { .. }, Raw::Bool(b)) => Value::Boolean(b),
            (kind, raw) => {
                return Err(err(format!("{key} is a {:?} parameter, the value {raw:?} has another type", kind.base_type())))
            }
        };
        check_set(var, value).map_err(&err)?;
        values.push((var, value));
    }
    match format.as_deref() {
        Some(FORMAT) => {}
        Some(f) => return Err(format!("format is {f:?}, this binary reads {FORMAT:?}")),
        None => return Err(format!("no format line (format = \"{FORMAT}\")")),
    }
    let guid = guid.ok_or("no guid (the GUID of the calibrated modelDescription.xml)")?;
    let base = base_guid.ok_or("no base_guid (the GUID of the binary the values are for)")?;
    if base != own_id {
        return Err(format!(
            "written for the binary with GUID {base}, but this binary's GUID is {own_id}: the start values may not fit \
             its variable table (export the calibrated FMU again from this FMU)"
        ));
    }
    if guid == own_id {
        return Err("its guid is the binary's own GUID: a calibrated modelDescription.xml has a GUID of its own".into());
    }
    check_values_guid(&guid, &base, &values)?;
    Ok(StartValues { guid, values })
}

/// The file's `guid` is the one its values give (see the module doc).
fn check_values_guid(guid: &str, base: &str, values: &[(&'static Variable, Value)]) -> Result<(), String> {
    let want = values_guid(base, values);
    if guid != want {
        return Err(format!(
            "its values give the GUID {want}, but its guid is {guid}: a start value was changed after the export (the GUID covers every value, to the last bit); export the calibrated FMU again"
        ));
    }
    Ok(())
}

/// The canonical text of start values: one line `name=r:<the 16 hex digits of the
/// f64's bits>`, `name=i:<decimal>` or `name=b:true|false` per value, each ending in
/// `\n`, the lines sorted (bytewise).
pub fn canonical(values: &[(&Variable, Value)]) -> String {
    let mut lines: Vec<String> = values
        .iter()
        .map(|(var, v)| match v {
            Value::Real(x) => format!("{}=r:{:016x}\n", var.name, x.to_bits()),
            Value::Integer(i) => format!("{}=i:{i}\n", var.name),
            Value::Boolean(b) => format!("{}=b:{b}\n", var.name),
        })
        .collect();
    lines.sort();
    lines.concat()
}

/// The GUID of a calibrated FMU whose binary has the GUID `base_guid` and whose start
/// values are `values`: UUID v5(namespace, [`canonical`]`(values)`), the namespace
/// UUID v5(URL, `urn:tvharness:start-values:<base_guid>`); braced, as GUIDs are written.
pub fn values_guid(base_guid: &str, values: &[(&Variable, Value)]) -> String {
    let ns = Uuid::new_v5(&Uuid::NAMESPACE_URL, format!("urn:tvharness:start-values:{base_guid}").as_bytes());
    Uuid::new_v5(&ns, canonical(values).as_bytes()).braced().to_string()
}
