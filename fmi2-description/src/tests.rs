//! The declaration macros and the range checks, on a small table of their
//! own (the models' tables are tested in their crates).

use crate::{check_set, check_value, BaseType, Causality, FmiEnum, FmiType, Initial, Kind, Value, Variability};

crate::fmi_enum! {
    /// A mode.
    pub enum Mode {
        /// First.
        A = 0,
        /// Second.
        B = 1,
        /// Third, after a gap.
        C = 3,
    }
}

crate::declare_variables! {
    /// Inputs.
    inputs: pub struct Inputs(input, continuous, default) {
        u: f64 = 0.5 => "u" @ U = 0, "An input", unit "m", min -1.0, max 1.0;
    }
    outputs: pub struct Outputs(output, continuous, calculated) {
        y: f64 => "y" @ Y = 10, "An output", unit "m";
    }
    params: pub struct Params(parameter, fixed, exact) {
        k: f64 = 2.0 => "k" @ K = 100, "A gain", min 1e-3, max 10.0;
        n: i32 = 3 => "n" @ N = 200, "A count", min 1, max 9;
        mode: Mode = Mode::B => "mode" @ MODE = 201, "A mode";
        on: bool = true => "on" @ ON = 300, "A switch";
    }
}

#[test]
fn the_table_follows_the_declaration() {
    let names: Vec<&str> = VARIABLES.iter().map(|v| v.name).collect();
    assert_eq!(names, ["u", "y", "k", "n", "mode", "on"]);
    assert_eq!(vr::K, 100);
    assert_eq!(var::U.causality, Causality::Input);
    assert_eq!(var::U.variability, Variability::Continuous);
    assert_eq!(var::U.initial, None);
    assert_eq!(var::Y.initial, Some(Initial::Calculated));
    assert_eq!(var::K.initial, Some(Initial::Exact));
    assert_eq!(
        var::U.kind,
        Kind::Real { start: Some(0.5), min: Some(-1.0), max: Some(1.0), unit: Some("m") }
    );
    assert_eq!(var::Y.kind, Kind::Real { start: None, min: None, max: None, unit: Some("m") });
    assert_eq!(var::N.kind, Kind::Integer { start: Some(3), min: Some(1), max: Some(9) });
    // An enumeration is an Integer with the range of its values.
    assert_eq!(var::MODE.kind, Kind::Integer { start: Some(1), min: Some(0), max: Some(3) });
    assert_eq!(var::ON.kind, Kind::Boolean { start: Some(true) });
    assert_eq!(var::K.description, "A gain");
}

#[test]
fn lookup_respects_the_base_type() {
    assert_eq!(lookup(BaseType::Real, 100).map(|v| v.name), Some("k"));
    assert_eq!(lookup(BaseType::Integer, 100), None);
    assert_eq!(lookup(BaseType::Integer, 201).map(|v| v.name), Some("mode"));
    assert_eq!(lookup(BaseType::Boolean, 300).map(|v| v.name), Some("on"));
    assert_eq!(lookup(BaseType::Real, 9999), None);
    assert_eq!(by_name("n").map(|v| v.value_reference), Some(200));
    for v in VARIABLES {
        assert_eq!(lookup(v.kind.base_type(), v.value_reference), Some(v));
    }
}

#[test]
fn structs_start_at_the_declared_values() {
    let p = Params::default();
    assert_eq!((p.k, p.n, p.mode, p.on), (2.0, 3, Mode::B, true));
    assert_eq!(Inputs::default().u, 0.5);
    assert_eq!(Outputs::default().y, 0.0);
}

#[test]
fn views_get_and_set_by_value_reference() {
    let (mut i, mut o, mut p) = (Inputs::default(), Outputs::default(), Params::default());
    o.y = 7.0;
    let v = Vars { inputs: &i, outputs: &o, params: &p };
    assert_eq!(v.get(BaseType::Real, vr::Y), Some(Value::Real(7.0)));
    assert_eq!(v.get(BaseType::Integer, vr::MODE), Some(Value::Integer(1)));
    assert_eq!(v.get(BaseType::Boolean, vr::ON), Some(Value::Boolean(true)));
    assert_eq!(v.get(BaseType::Real, vr::N), None);
    let mut w = VarsMut { inputs: &mut i, outputs: &mut o, params: &mut p };
    assert_eq!(w.set(BaseType::Integer, vr::MODE, Value::Integer(3)), Ok(true));
    assert!(w.set(BaseType::Integer, vr::MODE, Value::Integer(2)).unwrap_err().contains("mode"));
    assert_eq!(w.set(BaseType::Real, 12345, Value::Real(1.0)), Ok(false));
    assert_eq!(w.set(BaseType::Real, vr::U, Value::Real(-0.25)), Ok(true));
    assert_eq!((i.u, p.mode), (-0.25, Mode::C));
}

#[test]
fn enumerations() {
    assert_eq!((Mode::MIN, Mode::MAX), (0, 3));
    assert_eq!(Mode::from_i32(3), Some(Mode::C));
    assert_eq!(Mode::from_i32(2), None);
    assert_eq!(Mode::from_value(Value::Integer(0)), Some(Mode::A));
    assert_eq!(Mode::from_value(Value::Real(0.0)), None);
    assert_eq!(<Mode as FmiType>::BASE, BaseType::Integer);
}

#[test]
fn declared_ranges_are_the_checks() {
    // Parameters: inside, at the bounds, outside.
    assert!(check_value(&var::K, Value::Real(1e-3)).is_ok());
    assert!(check_value(&var::K, Value::Real(10.0)).is_ok());
    let e = check_value(&var::K, Value::Real(1e-4)).unwrap_err();
    assert_eq!(e, "k = 0.0001 is outside its declared range [0.001, 10.0]");
    assert!(check_value(&var::N, Value::Integer(10)).unwrap_err().contains("n = 10 is outside its declared range [1, 9]"));
    assert!(check_value(&var::MODE, Value::Integer(4)).unwrap_err().contains("[0, 3]"));
    // Non-finite Reals are refused everywhere.
    for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        assert!(check_value(&var::K, Value::Real(x)).unwrap_err().contains("not a finite number"));
        assert!(check_value(&var::U, Value::Real(x)).is_err());
    }
    // Inputs may leave their declared envelope.
    assert!(check_value(&var::U, Value::Real(5.0)).is_ok());
    // Types must match.
    assert!(check_value(&var::K, Value::Integer(1)).is_err());
    // Outputs cannot be set at all.
    assert!(check_set(&var::Y, Value::Real(0.0)).unwrap_err().contains("is an output"));
    assert!(check_set(&var::K, Value::Real(2.0)).is_ok());
}

#[test]
fn group_checks_and_bitwise_keys() {
    let mut p = Params::default();
    assert!(p.check().is_ok());
    let q = p;
    assert!(p.bits_eq(&q));
    p.k = 20.0;
    assert!(!p.bits_eq(&q));
    assert!(p.check().unwrap_err().starts_with("k = 20.0 is outside"));
    p.k = 2.0;
    assert!(p.bits_eq(&q));
    p.on = false;
    assert!(!p.bits_eq(&q));
    let mut i = Inputs::default();
    let j = i;
    i.u = -0.0;
    let mut z = j;
    z.u = 0.0;
    assert!(!i.bits_eq(&z), "-0.0 and 0.0 are different keys");
}

#[test]
fn enumerations_carry_their_items() {
    let e = Mode::ENUMERATION;
    assert_eq!(e.name, "Mode");
    let items: Vec<(&str, i32, &str)> = e.items.iter().map(|i| (i.name, i.value, i.description.trim())).collect();
    assert_eq!(items, [("A", 0, "First."), ("B", 1, "Second."), ("C", 3, "Third, after a gap.")]);
    assert_eq!(var::MODE.enumeration, Some(Mode::ENUMERATION));
    for v in [var::U, var::Y, var::K, var::N, var::ON] {
        assert_eq!(v.enumeration, None, "{}", v.name);
    }
}
