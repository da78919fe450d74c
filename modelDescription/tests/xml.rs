//! The TrackedVehicle's modelDescription.xml, parsed back and compared with
//! the declaration (the generic generator is `fmi2_description::xml`).

use fmi2_description::xml::*;
use model_description as table;
use model_description::{by_name, Causality, Initial, Kind, Variability, VARIABLES};

fn from_table() -> ModelDescription {
    ModelDescription::new(&table::INFO)
}

fn guid() -> String {
    from_table().guid()
}

fn model_description_xml() -> String {
    from_table().xml()
}
use quick_xml::events::Event;
use quick_xml::Reader;

/// A parsed element: name, attributes in document order, child elements.
#[derive(Debug)]
struct El {
    name: String,
    attrs: Vec<(String, String)>,
    children: Vec<El>,
}

impl El {
    fn attr(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }
    fn child(&self, name: &str) -> &El {
        let found: Vec<&El> = self.children.iter().filter(|c| c.name == name).collect();
        assert_eq!(
            found.len(),
            1,
            "expected exactly one <{name}> in <{}>",
            self.name
        );
        found[0]
    }
    fn children_named<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a El> + 'a {
        self.children.iter().filter(move |c| c.name == name)
    }
}

fn element(e: &quick_xml::events::BytesStart) -> El {
    let mut attrs = Vec::new();
    for a in e.attributes() {
        let a = a.expect("well-formed attribute");
        let key = String::from_utf8(a.key.as_ref().to_vec()).unwrap();
        assert!(
            !attrs.iter().any(|(k, _): &(String, String)| *k == key),
            "duplicate attribute {key}"
        );
        attrs.push((key, a.unescape_value().expect("valid escape").into_owned()));
    }
    El {
        name: String::from_utf8(e.name().as_ref().to_vec()).unwrap(),
        attrs,
        children: Vec::new(),
    }
}

/// Parses the whole document (quick-xml checks that end tags match) and
/// returns the root element.
fn parse(xml: &str) -> El {
    let mut reader = Reader::from_str(xml);
    let mut stack: Vec<El> = Vec::new();
    let mut root = None;
    let mut saw_decl = false;
    loop {
        match reader.read_event().expect("well-formed XML") {
            Event::Decl(_) => saw_decl = true,
            Event::Start(e) => stack.push(element(&e)),
            Event::Empty(e) => {
                let el = element(&e);
                match stack.last_mut() {
                    Some(parent) => parent.children.push(el),
                    None => panic!("empty root element"),
                }
            }
            Event::End(_) => {
                let el = stack.pop().expect("balanced");
                match stack.last_mut() {
                    Some(parent) => parent.children.push(el),
                    None => {
                        assert!(root.is_none(), "two root elements");
                        root = Some(el);
                    }
                }
            }
            Event::Text(t) => {
                assert!(
                    t.unescape().unwrap().trim().is_empty(),
                    "unexpected text content"
                )
            }
            Event::Comment(_) => {}
            Event::Eof => break,
            other => panic!("unexpected event {other:?}"),
        }
    }
    assert!(saw_decl, "no XML declaration");
    assert!(stack.is_empty(), "unclosed elements");
    root.expect("a root element")
}

fn causality(s: &str) -> Causality {
    match s {
        "parameter" => Causality::Parameter,
        "calculatedParameter" => Causality::CalculatedParameter,
        "input" => Causality::Input,
        "output" => Causality::Output,
        "local" => Causality::Local,
        _ => panic!("bad causality {s}"),
    }
}

fn variability(s: &str) -> Variability {
    match s {
        "constant" => Variability::Constant,
        "fixed" => Variability::Fixed,
        "tunable" => Variability::Tunable,
        "discrete" => Variability::Discrete,
        "continuous" => Variability::Continuous,
        _ => panic!("bad variability {s}"),
    }
}

fn initial(s: &str) -> Initial {
    match s {
        "exact" => Initial::Exact,
        "approx" => Initial::Approx,
        "calculated" => Initial::Calculated,
        _ => panic!("bad initial {s}"),
    }
}

fn opt_f64(el: &El, key: &str) -> Option<f64> {
    el.attr(key).map(|s| {
        s.parse::<f64>()
            .unwrap_or_else(|_| panic!("{key}={s} is not a double"))
    })
}

fn opt_i32(el: &El, key: &str) -> Option<i32> {
    el.attr(key).map(|s| {
        s.parse::<i32>()
            .unwrap_or_else(|_| panic!("{key}={s} is not an int"))
    })
}

#[test]
fn table_obeys_fmi_rules() {
    let problems = check_rules(&from_table());
    assert!(problems.is_empty(), "{problems:#?}");
}

#[test]
fn rule_checker_catches_violations() {
    let base = from_table();
    let out = base
        .variables
        .iter()
        .position(|v| v.causality == Causality::Output)
        .unwrap();
    let inp = base
        .variables
        .iter()
        .position(|v| v.causality == Causality::Input)
        .unwrap();
    let par = base.variables.iter().position(|v| v.name == "m").unwrap();

    // Calculated output with a start.
    let mut md = base.clone();
    if let Kind::Real { ref mut start, .. } = md.variables[out].kind {
        *start = Some(1.0);
    }
    assert_eq!(check_rules(&md).len(), 1, "{:?}", check_rules(&md));

    // Input without a start.
    let mut md = base.clone();
    if let Kind::Real { ref mut start, .. } = md.variables[inp].kind {
        *start = None;
    }
    assert_eq!(check_rules(&md).len(), 1);

    // Input with an initial attribute.
    let mut md = base.clone();
    md.variables[inp].initial = Some(Initial::Exact);
    assert_eq!(check_rules(&md).len(), 1);

    // Parameter that is continuous.
    let mut md = base.clone();
    md.variables[par].variability = Variability::Continuous;
    assert!(!check_rules(&md).is_empty());

    // Start outside [min, max], unknown unit, duplicate value reference, duplicate name.
    let mut md = base.clone();
    if let Kind::Real {
        ref mut start,
        ref mut unit,
        ..
    } = md.variables[par].kind
    {
        *start = Some(-1.0);
        *unit = Some("furlong");
    }
    assert_eq!(check_rules(&md).len(), 2);
    // (h: a parameter no `depends` refers to.)
    let h = base.variables.iter().position(|v| v.name == "h").unwrap();
    let mut md = base.clone();
    md.variables[h].value_reference = md.variables[out].value_reference;
    assert_eq!(check_rules(&md).len(), 1, "{:?}", check_rules(&md));

    // Model structure: a derivative of a non-state, two derivatives of one
    // state, a dependency on nothing or on an output, derivatives without ME.
    let der = base.variables.iter().position(|v| v.derivative_of.is_some()).unwrap();
    let mut md = base.clone();
    md.variables[der].derivative_of = Some(md.variables[par].value_reference);
    assert!(check_rules(&md).iter().any(|e| e.contains("must be a continuous output or local")), "{:?}", check_rules(&md));
    let mut md = base.clone();
    md.variables[der + 1].derivative_of = md.variables[der].derivative_of;
    assert!(check_rules(&md).iter().any(|e| e.contains("more than one derivative")));
    let mut md = base.clone();
    md.variables[der].depends = Some(&[9999]);
    assert!(check_rules(&md).iter().any(|e| e.contains("9999, which no variable has")));
    let ax = base.variables.iter().position(|v| v.name == "ax").unwrap();
    let mut md = base.clone();
    md.variables[der].depends = Some(&[16]);
    assert_eq!(md.variables[ax].value_reference, 16);
    assert!(check_rules(&md).iter().any(|e| e.contains("not an input, a parameter or a state")));
    let mut md = base.clone();
    md.model_exchange = None;
    assert!(check_rules(&md).iter().any(|e| e.contains("no Model Exchange interface")));
    let mut md = base.clone();
    md.variables[par].name = md.variables[out].name;
    assert_eq!(check_rules(&md).len(), 1);
}

#[test]
fn xml_is_well_formed_with_fmi_header() {
    let xml = model_description_xml();
    let root = parse(&xml);
    assert_eq!(root.name, "fmiModelDescription");
    assert_eq!(root.attr("fmiVersion"), Some("2.0"));
    assert_eq!(root.attr("modelName"), Some(table::MODEL_NAME));
    assert_eq!(root.attr("guid"), Some(guid().as_str()));
    assert_eq!(root.attr("variableNamingConvention"), Some("flat"));
    assert_eq!(root.attr("numberOfEventIndicators"), Some("6"));
    assert!(
        root.attr("generationDateAndTime").is_none(),
        "a date would make the GUID irreproducible"
    );
    for key in ["description", "author", "version", "generationTool"] {
        assert!(!root.attr(key).unwrap_or("").is_empty(), "{key} missing");
    }
    // Element order of the fmiModelDescription schema.
    let names: Vec<&str> = root.children.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "ModelExchange",
            "CoSimulation",
            "UnitDefinitions",
            "LogCategories",
            "DefaultExperiment",
            "ModelVariables",
            "ModelStructure"
        ]
    );
    let cs = root.child("CoSimulation");
    assert_eq!(cs.attr("modelIdentifier"), Some(table::MODEL_IDENTIFIER));
    assert_eq!(cs.attr("canGetAndSetFMUstate"), Some("true"));
    assert_eq!(cs.attr("canSerializeFMUstate"), Some("true"));
    assert_eq!(
        cs.attr("canHandleVariableCommunicationStepSize"),
        Some("true")
    );
    assert_eq!(cs.attr("needsExecutionTool"), Some("false"));
    assert_eq!(cs.attr("providesDirectionalDerivative"), Some("true"));
    let me = root.child("ModelExchange");
    assert_eq!(me.attr("modelIdentifier"), Some(table::MODEL_IDENTIFIER));
    for key in ["canGetAndSetFMUstate", "canSerializeFMUstate", "providesDirectionalDerivative"] {
        assert_eq!(me.attr(key), Some("true"), "{key}");
    }
    // The model needs fmi2CompletedIntegratorStep (its rest projection, hybrid::event_update).
    assert_eq!(me.attr("completedIntegratorStepNotNeeded"), Some("false"));

    let de = root.child("DefaultExperiment");
    assert_eq!(opt_f64(de, "startTime"), Some(0.0));
    assert_eq!(opt_f64(de, "stopTime"), Some(10.0));
    assert_eq!(opt_f64(de, "stepSize"), Some(0.01));
    let rtol = match by_name("rtol").unwrap().kind {
        Kind::Real { start, .. } => start,
        _ => unreachable!(),
    };
    assert_eq!(opt_f64(de, "tolerance"), rtol);
}

#[test]
fn units_and_log_categories_match_the_table() {
    let root = parse(&model_description_xml());
    let units: Vec<&El> = root
        .child("UnitDefinitions")
        .children_named("Unit")
        .collect();
    assert_eq!(units.len(), table::UNITS.len());
    for (el, u) in units.iter().zip(table::UNITS) {
        assert_eq!(el.attr("name"), Some(u.name));
        let base = el.child("BaseUnit");
        for (key, exp) in [("kg", u.kg), ("m", u.m), ("s", u.s), ("A", u.a), ("rad", u.rad)] {
            assert_eq!(
                opt_i32(base, key).unwrap_or(0),
                exp,
                "unit {} exponent {key}",
                u.name
            );
        }
        // No other exponents (K, mol, cd) or factor/offset.
        assert!(base
            .attrs
            .iter()
            .all(|(k, _)| ["kg", "m", "s", "A", "rad"].contains(&k.as_str())));
    }
    let cats: Vec<&El> = root
        .child("LogCategories")
        .children_named("Category")
        .collect();
    assert_eq!(cats.len(), table::LOG_CATEGORIES.len());
    for (el, (name, description)) in cats.iter().zip(table::LOG_CATEGORIES) {
        assert_eq!(el.attr("name"), Some(*name));
        assert_eq!(el.attr("description"), Some(*description));
    }
}

#[test]
fn every_variable_appears_once_with_its_attributes() {
    let root = parse(&model_description_xml());
    let svs: Vec<&El> = root
        .child("ModelVariables")
        .children_named("ScalarVariable")
        .collect();
    assert_eq!(svs.len(), VARIABLES.len());
    for v in VARIABLES {
        let matching: Vec<&&El> = svs
            .iter()
            .filter(|e| e.attr("name") == Some(v.name))
            .collect();
        assert_eq!(matching.len(), 1, "{} must appear exactly once", v.name);
        let e = matching[0];
        let n = v.name;
        assert_eq!(
            e.attr("valueReference").unwrap().parse::<u32>().unwrap(),
            v.value_reference,
            "{n}"
        );
        assert_eq!(e.attr("description"), Some(v.description), "{n}");
        assert_eq!(causality(e.attr("causality").unwrap()), v.causality, "{n}");
        assert_eq!(
            variability(e.attr("variability").unwrap()),
            v.variability,
            "{n}"
        );
        assert_eq!(e.attr("initial").map(initial), v.initial, "{n}");
        assert_eq!(e.children.len(), 1, "{n}: one type element");
        let t = &e.children[0];
        match v.kind {
            Kind::Real {
                start,
                min,
                max,
                unit,
            } => {
                assert_eq!(t.name, "Real", "{n}");
                // Exact round trip of the numbers.
                assert_eq!(opt_f64(t, "start"), start, "{n} start");
                assert_eq!(opt_f64(t, "min"), min, "{n} min");
                assert_eq!(opt_f64(t, "max"), max, "{n} max");
                assert_eq!(t.attr("unit"), unit, "{n} unit");
            }
            Kind::Integer { start, min, max } => {
                assert_eq!(t.name, "Integer", "{n}");
                assert_eq!(opt_i32(t, "start"), start, "{n} start");
                assert_eq!(opt_i32(t, "min"), min, "{n} min");
                assert_eq!(opt_i32(t, "max"), max, "{n} max");
            }
            Kind::Boolean { start } => {
                assert_eq!(t.name, "Boolean", "{n}");
                assert_eq!(t.attr("start").map(|s| s == "true"), start, "{n}");
                if let Some(s) = t.attr("start") {
                    assert!(s == "true" || s == "false");
                }
            }
            Kind::String { start } => {
                assert_eq!(t.name, "String", "{n}");
                assert_eq!(t.attr("start"), start, "{n}");
            }
        }
        // FMI rule restated on the XML itself: calculated means no start.
        let eff = e
            .attr("initial")
            .map(initial)
            .or(default_initial(v.causality, v.variability));
        if eff == Some(Initial::Calculated) {
            assert!(t.attr("start").is_none(), "{n}: calculated with start");
        }
        if v.causality == Causality::Input || matches!(eff, Some(Initial::Exact | Initial::Approx))
        {
            assert!(t.attr("start").is_some(), "{n}: needs a start");
        }
    }
}

#[test]
fn model_structure_points_at_outputs() {
    let root = parse(&model_description_xml());
    let svs: Vec<&El> = root
        .child("ModelVariables")
        .children_named("ScalarVariable")
        .collect();
    let ms = root.child("ModelStructure");
    let md = from_table();
    // Every Unknown has `dependencies`: ascending indices of knowns
    // (inputs, continuous states, and in InitialUnknowns parameters and
    // inputs only), as generated from the table.
    let index_list = |name: &str| -> Vec<usize> {
        ms.child(name)
            .children_named("Unknown")
            .map(|u| {
                let i = u.attr("index").unwrap().parse::<usize>().unwrap();
                let deps: Vec<usize> = u
                    .attr("dependencies")
                    .expect("dependencies declared")
                    .split_whitespace()
                    .map(|d| d.parse().unwrap())
                    .collect();
                assert!(deps.windows(2).all(|w| w[0] < w[1]), "{name} {i}: {deps:?} not ascending");
                for &d in &deps {
                    let k = &svs[d - 1];
                    let known = if name == "InitialUnknowns" {
                        matches!(k.attr("causality"), Some("input" | "parameter"))
                    } else {
                        k.attr("causality") == Some("input") || md.is_state(VARIABLES[d - 1].value_reference)
                    };
                    assert!(known, "{name} {i}: dependency {d} ({:?}) is not a known", k.attr("name"));
                }
                let expected = if name == "InitialUnknowns" {
                    md.init_dependencies(&VARIABLES[i - 1])
                } else {
                    md.ct_dependencies(&VARIABLES[i - 1])
                };
                assert_eq!(Some(deps), expected, "{name} {i}");
                i
            })
            .collect()
    };
    let outputs = index_list("Outputs");
    // Exactly the outputs, each once, ascending.
    let expected: Vec<usize> = svs
        .iter()
        .enumerate()
        .filter(|(_, e)| e.attr("causality") == Some("output"))
        .map(|(i, _)| i + 1)
        .collect();
    assert_eq!(outputs, expected);
    assert_eq!(
        outputs.len(),
        VARIABLES
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .count()
    );
    for &i in &outputs {
        assert_eq!(svs[i - 1].attr("causality"), Some("output"));
    }
    // Derivatives: the variables with a `derivative` attribute, in order.
    let derivatives = index_list("Derivatives");
    let expected: Vec<usize> = svs
        .iter()
        .enumerate()
        .filter(|(_, e)| e.children.first().is_some_and(|t| t.attr("derivative").is_some()))
        .map(|(i, _)| i + 1)
        .collect();
    assert_eq!(derivatives, expected);
    assert_eq!(derivatives.len(), 6);
    for &d in &derivatives {
        let state: usize = svs[d - 1].children[0].attr("derivative").unwrap().parse().unwrap();
        assert_eq!(svs[d - 1].attr("name").unwrap(), format!("der({})", svs[state - 1].attr("name").unwrap()));
    }
    // InitialUnknowns: the outputs and the derivatives (all calculated here).
    let initial_unknowns = index_list("InitialUnknowns");
    let mut expected: Vec<usize> = outputs
        .iter()
        .chain(&derivatives)
        .copied()
        .filter(|&i| {
            matches!(
                svs[i - 1].attr("initial").unwrap_or("calculated"),
                "calculated" | "approx"
            )
        })
        .collect();
    expected.sort_unstable();
    assert_eq!(initial_unknowns, expected);
    assert!(!initial_unknowns.is_empty());
}

#[test]
fn guid_is_deterministic_braced_and_in_the_xml() {
    let g = guid();
    assert_eq!(g, guid());
    assert_eq!(model_description_xml(), model_description_xml());
    let u = uuid::Uuid::parse_str(g.trim_start_matches('{').trim_end_matches('}')).unwrap();
    assert!(
        g.starts_with('{') && g.ends_with('}') && g.len() == 38,
        "{g}"
    );
    assert_eq!(u.get_version_num(), 5);
    assert_ne!(g, GUID_PLACEHOLDER);
    let xml = model_description_xml();
    assert_eq!(xml.matches(&g).count(), 1);
    assert!(!xml.contains(GUID_PLACEHOLDER));
    // The XML is the placeholder rendering with the GUID substituted.
    let md = from_table();
    assert_eq!(
        md.render(GUID_PLACEHOLDER).replace(GUID_PLACEHOLDER, &g),
        xml
    );
}

#[test]
fn guid_changes_when_the_content_changes() {
    let base = from_table();
    let g0 = base.guid();
    let par = base.variables.iter().position(|v| v.name == "c").unwrap();

    let mut md = base.clone();
    if let Kind::Real { ref mut start, .. } = md.variables[par].kind {
        *start = Some(68950.0);
    }
    assert_ne!(md.guid(), g0, "start value");

    let mut md = base.clone();
    md.variables[par].description = "something else";
    assert_ne!(md.guid(), g0, "description");

    let mut md = base.clone();
    md.variables[par].value_reference += 1000;
    assert_ne!(md.guid(), g0, "value reference");

    let mut md = base.clone();
    md.variables.pop();
    assert_ne!(md.guid(), g0, "variable removed");

    let mut md = base.clone();
    md.units[0].m = 2;
    assert_ne!(md.guid(), g0, "unit");

    let mut md = base.clone();
    md.variables.swap(0, 1);
    assert_ne!(md.guid(), g0, "order");

    // And an unchanged copy keeps it.
    assert_eq!(base.clone().guid(), g0);
}

#[test]
fn attribute_values_are_escaped_and_read_back() {
    let mut md = from_table();
    let tricky = "a <b> & \"c\" 'd' > e";
    md.variables[0].description = tricky;
    let xml = md.xml();
    assert!(xml.contains("'d'"), "apostrophes stay readable");
    let root = parse(&xml);
    let sv = root
        .child("ModelVariables")
        .children_named("ScalarVariable")
        .next()
        .unwrap();
    assert_eq!(sv.attr("description"), Some(tricky));
    // Whitespace control characters would not survive XML attribute-value
    // normalization (a newline reads back as a space in a conforming parser):
    // the rules refuse them, so a table with one does not build.
    for bad in ["second\nline", "tab\there", "cr\r"] {
        let mut md = from_table();
        md.variables[0].description = bad;
        let problems = check_rules(&md);
        assert_eq!(problems.len(), 1, "{bad:?}: {problems:?}");
        assert!(problems[0].contains("control character"), "{problems:?}");
    }
}
