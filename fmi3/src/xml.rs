//! `modelDescription.xml` of an FMI 3.0 FMU (Model Exchange and
//! Co-Simulation), written from typed structs (the schema's elements as
//! serde structs, serialized by quick-xml) from the same [`ModelInfo`] the
//! FMI 2.0 XML is written from, and the instantiation token.
//!
//! What differs from the FMI 2.0 XML (`fmi2_description::xml`), all from the
//! same table:
//!
//! - typed variables: `<Float64>` (Real; its unit through a `<Float64Type>`
//!   of that unit, `declaredType`), `<Int32>` (Integer),
//!   `<Enumeration declaredType=..>` (an enum-typed Integer, its items in
//!   `<TypeDefinitions><EnumerationType>`), `<Boolean>`, `<String>`;
//! - the layer's variables ([`crate::vr`]): `time` (causality independent)
//!   and one Float64 per event indicator, listed by `<EventIndicator>`;
//! - `<ModelStructure>` by value reference: `<Output>`,
//!   `<ContinuousStateDerivative>` (the state vector's order),
//!   `<InitialUnknown>`, `<EventIndicator>`; the `dependencies` of Outputs
//!   and derivatives are the inputs, continuous states and parameters of
//!   each row's `depends` (FMI 3.0 counts parameters among the knowns), a
//!   state that is an output depends on itself; those of InitialUnknowns are
//!   the knowns of initialization (as in the FMI 2.0 XML);
//! - the interface elements with the capability flags that are true (the
//!   rest are the schema's defaults, false): canGetAndSetFMUState,
//!   canSerializeFMUState, providesDirectionalDerivatives,
//!   providesAdjointDerivatives; Co-Simulation also
//!   canHandleVariableCommunicationStepSize and hasEventMode; Model Exchange
//!   also needsCompletedIntegratorStep.
//!
//! The instantiation token is a UUID v5 of the XML rendered with a
//! placeholder token (as the FMI 2.0 GUID is of its XML). The output is
//! deterministic.

use fmi2_description::xml::{
    causality_str, default_experiment, effective_initial, initial_str, log_categories, unit_definitions, variability_str,
    DefaultExperimentEl, LogCategories, ModelDescription as Md2, Real, UnitDefinitions,
};
use fmi2_description::{Causality, Kind, ModelInfo, Variable};
use serde::{Serialize, Serializer};

use crate::vr;

/// Stands in for the token while the token itself is derived.
pub const TOKEN_PLACEHOLDER: &str = "{00000000-0000-0000-0000-000000000000}";

/// Version of this generator (part of `generationTool`).
pub const GENERATOR_VERSION: &str = env!("CARGO_PKG_VERSION");

/// A model's FMI 3.0 description (the FMI 2.0 generator's owned copy of the
/// table, with the FMI 3.0 rendering).
#[derive(Debug, Clone)]
pub struct ModelDescription {
    pub md: Md2,
}

/// A list of value references (`dependencies`).
struct Vrs(Vec<u32>);

impl Serialize for Vrs {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.0.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(" "))
    }
}

#[derive(Serialize)]
#[serde(rename = "fmiModelDescription")]
struct FmiModelDescription<'a> {
    #[serde(rename = "@fmiVersion")]
    fmi_version: &'a str,
    #[serde(rename = "@modelName")]
    model_name: &'a str,
    #[serde(rename = "@instantiationToken")]
    instantiation_token: &'a str,
    #[serde(rename = "@description")]
    description: std::borrow::Cow<'a, str>,
    #[serde(rename = "@author")]
    author: &'a str,
    #[serde(rename = "@version")]
    version: &'a str,
    #[serde(rename = "@license")]
    license: &'a str,
    #[serde(rename = "@generationTool")]
    generation_tool: String,
    #[serde(rename = "@variableNamingConvention")]
    variable_naming_convention: &'a str,
    #[serde(rename = "ModelExchange", skip_serializing_if = "Option::is_none")]
    model_exchange: Option<Interface<'a>>,
    #[serde(rename = "CoSimulation")]
    co_simulation: Interface<'a>,
    #[serde(rename = "UnitDefinitions", skip_serializing_if = "Option::is_none")]
    unit_definitions: Option<UnitDefinitions<'a>>,
    #[serde(rename = "TypeDefinitions", skip_serializing_if = "Option::is_none")]
    type_definitions: Option<TypeDefinitions<'a>>,
    #[serde(rename = "LogCategories", skip_serializing_if = "Option::is_none")]
    log_categories: Option<LogCategories<'a>>,
    #[serde(rename = "DefaultExperiment")]
    default_experiment: DefaultExperimentEl,
    #[serde(rename = "ModelVariables")]
    model_variables: ModelVariables<'a>,
    #[serde(rename = "ModelStructure")]
    model_structure: ModelStructure,
}

fn is_empty(s: &std::borrow::Cow<'_, str>) -> bool {
    s.is_empty()
}

fn is_false(b: &bool) -> bool {
    !*b
}

/// `<ModelExchange>` or `<CoSimulation>`: the flags that are true (the
/// schema's default for every flag is false).
#[derive(Serialize)]
struct Interface<'a> {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: &'a str,
    #[serde(rename = "@canGetAndSetFMUState", skip_serializing_if = "is_false")]
    can_get_and_set_fmu_state: bool,
    #[serde(rename = "@canSerializeFMUState", skip_serializing_if = "is_false")]
    can_serialize_fmu_state: bool,
    #[serde(rename = "@providesDirectionalDerivatives", skip_serializing_if = "is_false")]
    provides_directional_derivatives: bool,
    #[serde(rename = "@providesAdjointDerivatives", skip_serializing_if = "is_false")]
    provides_adjoint_derivatives: bool,
    /// Model Exchange: the layer passes fmi3CompletedIntegratorStep to
    /// `ModelExchange::completed_integrator_step`, which tells a model a point its
    /// importer's integrator stepped to from one the importer set (the
    /// TrackedVehicle's rest projection needs that; FMI 2.0:
    /// completedIntegratorStepNotNeeded="false").
    #[serde(rename = "@needsCompletedIntegratorStep", skip_serializing_if = "is_false")]
    needs_completed_integrator_step: bool,
    #[serde(rename = "@canHandleVariableCommunicationStepSize", skip_serializing_if = "is_false")]
    can_handle_variable_communication_step_size: bool,
    #[serde(rename = "@hasEventMode", skip_serializing_if = "is_false")]
    has_event_mode: bool,
}

#[derive(Serialize)]
struct TypeDefinitions<'a> {
    #[serde(rename = "Float64Type")]
    floats: Vec<Float64Type<'a>>,
    #[serde(rename = "EnumerationType")]
    enumerations: Vec<EnumerationType<'a>>,
}

/// One per unit the Float64 variables use: the variables declare their unit
/// through `declaredType` (as the Reference-FMUs do; some importers read
/// `unit` only from a type definition).
#[derive(Serialize)]
struct Float64Type<'a> {
    #[serde(rename = "@name")]
    name: &'a str,
    #[serde(rename = "@unit")]
    unit: &'a str,
}

#[derive(Serialize)]
struct EnumerationType<'a> {
    #[serde(rename = "@name")]
    name: &'a str,
    #[serde(rename = "Item")]
    items: Vec<Item<'a>>,
}

#[derive(Serialize)]
struct Item<'a> {
    #[serde(rename = "@name")]
    name: &'a str,
    #[serde(rename = "@value")]
    value: i32,
    #[serde(rename = "@description", skip_serializing_if = "str::is_empty")]
    description: &'a str,
}

#[derive(Serialize)]
struct ModelVariables<'a> {
    #[serde(rename = "$value")]
    variables: Vec<VariableEl<'a>>,
}

/// The attributes every variable element has.
#[derive(Serialize)]
struct Common<'a> {
    #[serde(rename = "@name")]
    name: &'a str,
    #[serde(rename = "@valueReference")]
    value_reference: u32,
    #[serde(rename = "@description", skip_serializing_if = "is_empty")]
    description: std::borrow::Cow<'a, str>,
    #[serde(rename = "@causality")]
    causality: &'static str,
    #[serde(rename = "@variability")]
    variability: &'static str,
    #[serde(rename = "@initial", skip_serializing_if = "Option::is_none")]
    initial: Option<&'static str>,
}

#[derive(Serialize)]
struct StartEl<'a> {
    #[serde(rename = "@value")]
    value: &'a str,
}

#[derive(Serialize)]
enum VariableEl<'a> {
    Float64 {
        #[serde(flatten)]
        common: Common<'a>,
        /// The Float64Type of the variable's unit.
        #[serde(rename = "@declaredType", skip_serializing_if = "Option::is_none")]
        declared_type: Option<&'a str>,
        #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
        min: Option<Real>,
        #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
        max: Option<Real>,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<Real>,
        /// The value reference of the state this is the derivative of.
        #[serde(rename = "@derivative", skip_serializing_if = "Option::is_none")]
        derivative: Option<u32>,
    },
    Int32 {
        #[serde(flatten)]
        common: Common<'a>,
        #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
        min: Option<i32>,
        #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
        max: Option<i32>,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<i32>,
    },
    Enumeration {
        #[serde(flatten)]
        common: Common<'a>,
        #[serde(rename = "@declaredType")]
        declared_type: &'a str,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<i32>,
    },
    Boolean {
        #[serde(flatten)]
        common: Common<'a>,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<bool>,
    },
    String {
        #[serde(flatten)]
        common: Common<'a>,
        #[serde(rename = "Start", skip_serializing_if = "Option::is_none")]
        start: Option<StartEl<'a>>,
    },
}

#[derive(Serialize)]
struct ModelStructure {
    #[serde(rename = "$value")]
    elements: Vec<StructureEl>,
}

#[derive(Serialize)]
enum StructureEl {
    Output(Unknown),
    ContinuousStateDerivative(Unknown),
    InitialUnknown(Unknown),
    EventIndicator(Unknown),
}

#[derive(Serialize)]
struct Unknown {
    #[serde(rename = "@valueReference")]
    value_reference: u32,
    #[serde(rename = "@dependencies", skip_serializing_if = "Option::is_none")]
    dependencies: Option<Vrs>,
}

/// The FMI 2.0 function names the table's descriptions mention, and their
/// FMI 3.0 counterparts (the same text serves both XMLs).
pub const FMI3_WORDING: [(&str, &str); 4] = [
    ("fmi2SetupExperiment", "fmi3EnterInitializationMode"),
    ("fmi2NewDiscreteStates", "fmi3UpdateDiscreteStates"),
    ("fmi2GetDerivatives", "fmi3GetContinuousStateDerivatives"),
    ("fmi2GetReal", "fmi3GetFloat64"),
];

/// `s` with the FMI 2.0 function names of [`FMI3_WORDING`] replaced.
pub fn fmi3_wording(s: &str) -> std::borrow::Cow<'_, str> {
    if !s.contains("fmi2") {
        return s.into();
    }
    let mut out = s.to_string();
    for (a, b) in FMI3_WORDING {
        out = out.replace(a, b);
    }
    out.into()
}

/// The name of the k-th (0-based) event indicator variable.
pub fn event_indicator_name(k: usize) -> String {
    format!("eventIndicator[{}]", k + 1)
}

impl ModelDescription {
    pub fn new(info: &ModelInfo) -> Self {
        ModelDescription { md: Md2::new(info) }
    }

    fn var(&self, vr: u32) -> Option<&Variable> {
        self.md.variables.iter().find(|v| v.value_reference == vr)
    }

    fn number_of_event_indicators(&self) -> usize {
        self.md.model_exchange.map_or(0, |m| m.number_of_event_indicators as usize)
    }

    /// The enumerations the table uses, each once, in table order.
    pub fn enumerations(&self) -> Vec<&'static fmi2_description::Enumeration> {
        let mut out: Vec<&'static fmi2_description::Enumeration> = Vec::new();
        for e in self.md.variables.iter().filter_map(|v| v.enumeration) {
            if !out.iter().any(|o| o.name == e.name) {
                out.push(e);
            }
        }
        out
    }

    /// The units of the Float64 variables, each once, in the order of the
    /// unit definitions (the names of their Float64Types).
    pub fn float_units(&self) -> Vec<&'static str> {
        self.md
            .units
            .iter()
            .map(|u| u.name)
            .filter(|u| self.md.variables.iter().any(|v| matches!(v.kind, Kind::Real { unit: Some(w), .. } if w == *u)))
            .collect()
    }

    /// Dependencies of an Output or a ContinuousStateDerivative (sorted
    /// value references): a state depends on itself; else the inputs,
    /// continuous states and parameters of its `depends` (`None`: not declared).
    pub fn dependencies(&self, v: &Variable) -> Option<Vec<u32>> {
        if self.md.is_state(v.value_reference) {
            return Some(vec![v.value_reference]);
        }
        let mut out: Vec<u32> = v
            .depends?
            .iter()
            .copied()
            .filter(|&d| {
                self.var(d).is_some_and(|w| {
                    matches!(w.causality, Causality::Input | Causality::Parameter) || self.md.is_state(d)
                })
            })
            .collect();
        out.sort_unstable();
        out.dedup();
        Some(out)
    }

    /// Dependencies of an InitialUnknown: the knowns of Initialization Mode
    /// (inputs, initial = exact), as value references.
    pub fn initial_dependencies(&self, v: &Variable) -> Option<Vec<u32>> {
        let idx = self.md.init_dependencies(v)?;
        let mut out: Vec<u32> = idx.iter().map(|&i| self.md.variables[i - 1].value_reference).collect();
        out.sort_unstable();
        Some(out)
    }

    fn variable_el<'a>(&'a self, v: &'a Variable) -> VariableEl<'a> {
        let common = Common {
            name: v.name,
            value_reference: v.value_reference,
            description: fmi3_wording(v.description),
            causality: causality_str(v.causality),
            variability: variability_str(v.variability),
            initial: v.initial.map(initial_str),
        };
        match (v.kind, v.enumeration) {
            (Kind::Real { start, min, max, unit }, _) => VariableEl::Float64 {
                common,
                declared_type: unit,
                min: min.map(Real),
                max: max.map(Real),
                start: start.map(Real),
                derivative: v.derivative_of,
            },
            (Kind::Integer { start, .. }, Some(e)) => VariableEl::Enumeration { common, declared_type: e.name, start },
            (Kind::Integer { start, min, max }, None) => VariableEl::Int32 { common, min, max, start },
            (Kind::Boolean { start }, _) => VariableEl::Boolean { common, start },
            (Kind::String { start }, _) => VariableEl::String { common, start: start.map(|value| StartEl { value }) },
        }
    }

    fn schema<'a>(&'a self, token: &'a str, indicator_names: &'a [String]) -> FmiModelDescription<'a> {
        let md = &self.md;
        let de = &md.default_experiment;
        let ddr = md.provides_directional_derivative;
        let interface = |cs: bool| Interface {
            model_identifier: md.model_identifier,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
            provides_directional_derivatives: ddr,
            provides_adjoint_derivatives: ddr,
            needs_completed_integrator_step: !cs,
            can_handle_variable_communication_step_size: cs,
            has_event_mode: cs,
        };
        let mut variables = vec![VariableEl::Float64 {
            common: Common {
                name: "time",
                value_reference: vr::TIME,
                description: "Simulation time (the independent variable)".into(),
                causality: "independent",
                variability: "continuous",
                initial: None,
            },
            declared_type: None,
            min: None,
            max: None,
            start: None,
            derivative: None,
        }];
        variables.extend(md.variables.iter().map(|v| self.variable_el(v)));
        variables.extend(indicator_names.iter().enumerate().map(|(k, name)| VariableEl::Float64 {
            common: Common {
                name,
                value_reference: vr::FIRST_EVENT_INDICATOR + k as u32,
                description: "An event indicator of Model Exchange (the model's mode changes: a sign change is an event)".into(),
                causality: "local",
                variability: "continuous",
                initial: Some("calculated"),
            },
            declared_type: None,
            min: None,
            max: None,
            start: None,
            derivative: None,
        }));
        let mut structure = Vec::new();
        for v in md.variables.iter().filter(|v| v.causality == Causality::Output) {
            structure.push(StructureEl::Output(Unknown {
                value_reference: v.value_reference,
                dependencies: self.dependencies(v).map(Vrs),
            }));
        }
        for v in md.variables.iter().filter(|v| v.derivative_of.is_some()) {
            structure.push(StructureEl::ContinuousStateDerivative(Unknown {
                value_reference: v.value_reference,
                dependencies: self.dependencies(v).map(Vrs),
            }));
        }
        for i in md.initial_unknown_indices() {
            let v = &md.variables[i - 1];
            structure.push(StructureEl::InitialUnknown(Unknown {
                value_reference: v.value_reference,
                dependencies: self.initial_dependencies(v).map(Vrs),
            }));
        }
        for k in 0..indicator_names.len() {
            structure.push(StructureEl::EventIndicator(Unknown {
                value_reference: vr::FIRST_EVENT_INDICATOR + k as u32,
                dependencies: None,
            }));
        }
        let enums = self.enumerations();
        let units = self.float_units();
        FmiModelDescription {
            fmi_version: "3.0",
            model_name: md.model_name,
            instantiation_token: token,
            description: fmi3_wording(md.description),
            author: md.author,
            version: md.version,
            license: md.license,
            generation_tool: format!("fmi3 {GENERATOR_VERSION} (Rust, generated from the variable table)"),
            variable_naming_convention: "flat",
            model_exchange: md.model_exchange.map(|_| interface(false)),
            co_simulation: interface(true),
            unit_definitions: unit_definitions(&md.units),
            type_definitions: (!enums.is_empty() || !units.is_empty()).then(|| TypeDefinitions {
                floats: units.iter().map(|&u| Float64Type { name: u, unit: u }).collect(),
                enumerations: enums
                    .iter()
                    .map(|e| EnumerationType {
                        name: e.name,
                        items: e
                            .items
                            .iter()
                            .map(|i| Item { name: i.name, value: i.value, description: i.description.trim() })
                            .collect(),
                    })
                    .collect(),
            }),
            log_categories: log_categories(&md.log_categories),
            default_experiment: default_experiment(de),
            model_variables: ModelVariables { variables },
            model_structure: ModelStructure { elements: structure },
        }
    }

    /// The XML with the given token.
    pub fn render(&self, token: &str) -> String {
        let names: Vec<String> = (0..self.number_of_event_indicators()).map(event_indicator_name).collect();
        let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        let mut ser = quick_xml::se::Serializer::new(&mut s);
        ser.indent(' ', 2);
        self.schema(token, &names).serialize(ser).expect("the schema structs serialize to XML");
        s.push('\n');
        s
    }

    /// UUID v5 (braced) of the XML rendered with [`TOKEN_PLACEHOLDER`], in
    /// the namespace of the model identifier.
    pub fn instantiation_token(&self) -> String {
        let namespace = uuid::Uuid::new_v5(
            &uuid::Uuid::NAMESPACE_URL,
            format!("urn:fmi3:{}:modelDescription", self.md.model_identifier).as_bytes(),
        );
        uuid::Uuid::new_v5(&namespace, self.render(TOKEN_PLACEHOLDER).as_bytes()).braced().to_string()
    }

    /// The complete XML, token filled in.
    pub fn xml(&self) -> String {
        self.render(&self.instantiation_token())
    }
}

/// The FMI 3.0 rules the table must follow, one message per violation
/// (empty: valid): the FMI 2.0 rules that FMI 3.0 keeps (causality,
/// variability, initial, start, min/max, units, names, the structure of
/// `derivative_of` and `depends`: `fmi2_description::xml::check_rules`), and
/// FMI 3.0's own: value references unique over all variables and free of
/// the layer's (`time`, the event indicators), no table variable named like
/// a layer variable, enumerations with unique item names and values whose
/// start is one of the items and whose name is no variable's, a Model
/// Exchange interface with its event indicators.
pub fn check_rules(d: &ModelDescription) -> Vec<String> {
    let md = &d.md;
    let mut errors = fmi2_description::xml::check_rules(md);
    let info_free = md.variables.iter().all(|v| {
        vr::special_of_count(d.number_of_event_indicators(), v.value_reference).is_none()
    });
    if !info_free {
        errors.push(format!(
            "a variable uses a value reference of the FMI 3.0 layer (time = {}, event indicators from {})",
            vr::TIME,
            vr::FIRST_EVENT_INDICATOR
        ));
    }
    for (i, v) in md.variables.iter().enumerate() {
        if md.variables[..i].iter().any(|w| w.value_reference == v.value_reference) {
            errors.push(format!("{}: value reference {} is not unique (FMI 3.0: over all variables)", v.name, v.value_reference));
        }
        let layer_name = v.name == "time"
            || (0..d.number_of_event_indicators()).any(|k| event_indicator_name(k) == v.name);
        if layer_name {
            errors.push(format!("{}: the FMI 3.0 layer declares a variable of this name", v.name));
        }
        if let (Some(e), Kind::Integer { start, .. }) = (v.enumeration, v.kind) {
            if let Some(s) = start {
                if !e.items.iter().any(|it| it.value == s) {
                    errors.push(format!("{}: start {s} is not an item of {}", v.name, e.name));
                }
            }
        }
        if v.enumeration.is_some() && !matches!(v.kind, Kind::Integer { .. }) {
            errors.push(format!("{}: an enumeration must be an Integer", v.name));
        }
        if v.causality != Causality::Input && effective_initial(v).is_none() {
            errors.push(format!("{}: no initial", v.name));
        }
    }
    for e in d.enumerations() {
        if e.items.is_empty() {
            errors.push(format!("enumeration {}: no items", e.name));
        }
        for (k, it) in e.items.iter().enumerate() {
            if e.items[..k].iter().any(|o| o.name == it.name || o.value == it.value) {
                errors.push(format!("enumeration {}: item {} repeats a name or a value", e.name, it.name));
            }
        }
        if md.variables.iter().any(|v| v.name == e.name) {
            errors.push(format!("enumeration {}: a variable has the same name", e.name));
        }
        if d.enumerations().iter().filter(|o| o.name == e.name).count() > 1 {
            errors.push(format!("enumeration {}: two different enumerations of this name", e.name));
        }
    }
    if md.model_exchange.is_none() {
        errors.push("the FMI 3.0 layer exports Model Exchange: the model must declare it".into());
    }
    errors
}

/// For a model crate's build script: check the table against the FMI 3.0
/// rules (a violation fails the build) and write
/// `$OUT_DIR/instantiation_token.rs`, the expression behind the crate's
/// token constant: `include!(concat!(env!("OUT_DIR"), "/instantiation_token.rs"))`.
/// A `#[used]` static keeps the token's bytes in the binary, so that the
/// packager finds exactly this table's token in it.
pub fn build_script_token(info: &ModelInfo) {
    let d = ModelDescription::new(info);
    let problems = check_rules(&d);
    if !problems.is_empty() {
        panic!("the variable table of {} breaks FMI 3.0 rules:\n  {}", info.model_name, problems.join("\n  "));
    }
    let token = d.instantiation_token();
    assert!(token.is_ascii());
    let expr = format!(
        "{{ #[used] static TOKEN_IN_BINARY: [u8; {n}] = *b{token:?}; {token:?} }}",
        n = token.len()
    );
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR: run from a build script"));
    std::fs::write(out.join("instantiation_token.rs"), expr).expect("write instantiation_token.rs");
}
