//! `modelDescription.xml` of an FMI 2.0 FMU (Co-Simulation, and Model
//! Exchange when the model declares it), written from typed structs (the
//! schema's elements as serde structs, serialized by quick-xml) from a
//! model's [`ModelInfo`]. The XML is never edited by hand.
//!
//! `<ModelStructure>` is generated from the table: `<Outputs>` (a continuous
//! state that is an output depends on itself; another output on the inputs
//! and states of its `depends`), `<Derivatives>` (the rows with
//! `derivative_of`, in table order: the state vector's order, with the inputs
//! and states of their `depends`) and `<InitialUnknowns>` (outputs, states
//! and derivatives with initial approx/calculated, calculated parameters; the
//! knowns of initialization they depend on: their `depends` with every
//! calculated state replaced by what its start depends on). A row without
//! `depends` gets no `dependencies` attribute (it depends on all knowns).
//!
//! The GUID is a UUID v5 of the XML rendered with a placeholder GUID, so any
//! change of the table (or of this generator's output) changes the GUID. The
//! output is deterministic: no generation date, fixed attribute order.

use crate::{
    BaseType, Causality, DefaultExperiment, Initial, Kind, ModelExchangeInfo, ModelInfo, Unit, Variability, Variable,
};
use serde::{Serialize, Serializer};

/// Stands in for the GUID while the GUID itself is derived.
pub const GUID_PLACEHOLDER: &str = "{00000000-0000-0000-0000-000000000000}";

/// Version of this generator (part of `generationTool`).
pub const GENERATOR_VERSION: &str = env!("CARGO_PKG_VERSION");

/// Everything the XML is made of: a model's [`ModelInfo`] as owned, editable
/// values ([`ModelDescription::new`]); tests build variants to check that the
/// GUID follows the content.
#[derive(Debug, Clone)]
pub struct ModelDescription {
    pub model_name: &'static str,
    pub model_identifier: &'static str,
    pub description: &'static str,
    pub author: &'static str,
    pub version: &'static str,
    pub license: &'static str,
    pub variables: Vec<Variable>,
    pub units: Vec<Unit>,
    pub log_categories: Vec<(&'static str, &'static str)>,
    pub default_experiment: DefaultExperiment,
    pub model_exchange: Option<ModelExchangeInfo>,
    pub provides_directional_derivative: bool,
}

/// The `initial` an FMI 2.0 importer assumes when the attribute is absent
/// (FMI 2.0 spec, section 2.2.7), `None` where `initial` is not allowed.
pub fn default_initial(c: Causality, v: Variability) -> Option<Initial> {
    use Causality as C;
    use Variability as V;
    match (c, v) {
        (C::Input, _) => None,
        (_, V::Constant) => Some(Initial::Exact),
        (C::Parameter, _) => Some(Initial::Exact),
        (C::CalculatedParameter, _) | (C::Output, _) | (C::Local, _) => Some(Initial::Calculated),
    }
}

/// The effective `initial` of a variable: its own, else the FMI default.
pub fn effective_initial(v: &Variable) -> Option<Initial> {
    v.initial.or_else(|| default_initial(v.causality, v.variability))
}

/// xs:double text that parses back to the same f64 (Rust's shortest
/// round-trip form: `0.025`, `1e-6`, `10000000.0`).
pub fn fmt_real(x: f64) -> String {
    format!("{x:?}")
}

fn has_start(k: &Kind) -> bool {
    match k {
        Kind::Real { start, .. } => start.is_some(),
        Kind::Integer { start, .. } => start.is_some(),
        Kind::Boolean { start } => start.is_some(),
        Kind::String { start } => start.is_some(),
    }
}

/// `min <= max` and `start` within them, where given.
fn check_range<T: PartialOrd + Copy>(
    n: &str,
    start: Option<T>,
    min: Option<T>,
    max: Option<T>,
    errors: &mut Vec<String>,
) {
    if let (Some(lo), Some(hi)) = (min, max) {
        if lo > hi {
            errors.push(format!("{n}: min > max"));
        }
    }
    if let (Some(s), Some(lo)) = (start, min) {
        if s < lo {
            errors.push(format!("{n}: start < min"));
        }
    }
    if let (Some(s), Some(hi)) = (start, max) {
        if s > hi {
            errors.push(format!("{n}: start > max"));
        }
    }
}

/// XML normalizes whitespace characters in attribute values to spaces (and
/// the serializer writes them as they are), so text that ends up in an
/// attribute must not contain control characters.
fn check_text(what: &str, s: &str, errors: &mut Vec<String>) {
    if s.chars().any(char::is_control) {
        errors.push(format!(
            "{what}: contains a control character (newline, tab, ...), which XML attribute \
             normalization would change"
        ));
    }
}

/// Checks the FMI 2.0 rules on causality, variability, initial, start,
/// min/max, units and value references (FMI 2.0 spec, section 2.2.7).
/// Returns one message per violation; empty means valid.
pub fn check_rules(md: &ModelDescription) -> Vec<String> {
    use Causality as C;
    use Variability as V;
    let mut errors = Vec::new();
    check_text("model description", md.description, &mut errors);
    for (i, v) in md.variables.iter().enumerate() {
        let n = v.name;
        if n.is_empty() {
            errors.push(format!("variable {}: empty name", i + 1));
        }
        check_text(n, n, &mut errors);
        check_text(n, v.description, &mut errors);
        if md.variables[..i].iter().any(|w| w.name == n) {
            errors.push(format!("{n}: duplicate name"));
        }
        if md.variables[..i]
            .iter()
            .any(|w| w.value_reference == v.value_reference && w.kind.base_type() == v.kind.base_type())
        {
            errors.push(format!("{n}: duplicate value reference {} for its type", v.value_reference));
        }
        let combo_ok = match v.variability {
            V::Constant => matches!(v.causality, C::Output | C::Local),
            V::Fixed | V::Tunable => matches!(v.causality, C::Parameter | C::CalculatedParameter | C::Local),
            V::Discrete | V::Continuous => matches!(v.causality, C::Input | C::Output | C::Local),
        };
        if !combo_ok {
            errors.push(format!(
                "{n}: causality {:?} with variability {:?} is not allowed",
                v.causality, v.variability
            ));
        }
        if v.variability == V::Continuous && v.kind.base_type() != BaseType::Real {
            errors.push(format!("{n}: only Real variables can be continuous"));
        }
        // Allowed values of `initial` (spec table in 2.2.7).
        if let Some(init) = v.initial {
            let allowed: &[Initial] = match (v.causality, v.variability) {
                (C::Input, _) => &[],
                (_, V::Constant) => &[Initial::Exact],
                (C::Parameter, _) => &[Initial::Exact],
                (C::CalculatedParameter, _) => &[Initial::Calculated, Initial::Approx],
                (C::Local, V::Fixed | V::Tunable) => &[Initial::Calculated, Initial::Approx],
                (C::Output | C::Local, _) => &[Initial::Calculated, Initial::Approx, Initial::Exact],
            };
            if !allowed.contains(&init) {
                errors.push(format!(
                    "{n}: initial {:?} not allowed for {:?}/{:?}",
                    init, v.causality, v.variability
                ));
            }
        }
        let needs_start = v.causality == C::Input
            || matches!(effective_initial(v), Some(Initial::Exact) | Some(Initial::Approx));
        let start_forbidden = effective_initial(v) == Some(Initial::Calculated);
        if needs_start && !has_start(&v.kind) {
            errors.push(format!("{n}: needs a start value"));
        }
        if start_forbidden && has_start(&v.kind) {
            errors.push(format!("{n}: initial=\"calculated\" must not have a start value"));
        }
        match v.kind {
            Kind::Real { start, min, max, unit } => {
                for x in [start, min, max].into_iter().flatten() {
                    if !x.is_finite() {
                        errors.push(format!("{n}: non-finite start/min/max"));
                    }
                }
                check_range(n, start, min, max, &mut errors);
                if let Some(u) = unit {
                    if !md.units.iter().any(|d| d.name == u) {
                        errors.push(format!("{n}: unit {u:?} is not in UnitDefinitions"));
                    }
                }
            }
            Kind::Integer { start, min, max } => check_range(n, start, min, max, &mut errors),
            Kind::Boolean { .. } => {}
            Kind::String { start } => {
                if let Some(s) = start {
                    check_text(n, s, &mut errors);
                }
            }
        }
    }
    check_structure(md, &mut errors);
    for (i, u) in md.units.iter().enumerate() {
        if md.units[..i].iter().any(|w| w.name == u.name) {
            errors.push(format!("unit {}: duplicate", u.name));
        }
    }
    for (name, description) in &md.log_categories {
        check_text(name, description, &mut errors);
    }
    errors
}

/// The rules on `derivative_of` and `depends` (the `<ModelStructure>` they
/// generate must be valid).
fn check_structure(md: &ModelDescription, errors: &mut Vec<String>) {
    let by_vr = |vr: u32| md.variables.iter().filter(move |w| w.value_reference == vr);
    for v in &md.variables {
        let n = v.name;
        if let Some(s) = v.derivative_of {
            if v.kind.base_type() != BaseType::Real || v.variability != Variability::Continuous {
                errors.push(format!("{n}: a derivative must be a continuous Real"));
            }
            match by_vr(s).find(|w| w.kind.base_type() == BaseType::Real) {
                None => errors.push(format!("{n}: derivative_of value reference {s}: no Real variable has it")),
                Some(w) => {
                    if w.variability != Variability::Continuous || !matches!(w.causality, Causality::Output | Causality::Local) {
                        errors.push(format!("{n}: the state {} must be a continuous output or local", w.name));
                    }
                    if w.derivative_of.is_some() {
                        errors.push(format!("{n}: the state {} is itself a derivative (only first-order states)", w.name));
                    }
                }
            }
            if md.variables.iter().filter(|w| w.derivative_of == Some(s)).count() > 1 {
                errors.push(format!("{n}: the state with value reference {s} has more than one derivative"));
            }
        }
        for &d in v.depends.unwrap_or(&[]) {
            let mut hits = by_vr(d);
            match (hits.next(), hits.next()) {
                (None, _) => errors.push(format!("{n}: depends on value reference {d}, which no variable has")),
                (Some(_), Some(_)) => errors.push(format!("{n}: depends on value reference {d}, which is ambiguous")),
                (Some(w), None) => {
                    let state = md.is_state(w.value_reference);
                    if !(state || matches!(w.causality, Causality::Input | Causality::Parameter)) {
                        errors.push(format!("{n}: depends on {}, which is not an input, a parameter or a state", w.name));
                    }
                }
            }
        }
    }
    if md.model_exchange.is_none() && md.variables.iter().any(|v| v.derivative_of.is_some()) {
        errors.push("the table declares derivatives but the model has no Model Exchange interface".into());
    }
}

// ---- the schema's elements, as serde structs -------------------------------
// Attributes are the fields named "@...", child elements the others, in the
// order of the fmiModelDescription schema.

/// An xs:double written in Rust's shortest round-trip form ([`fmt_real`]).
/// (This and the elements below that FMI 3.0 has unchanged, the unit
/// definitions, log categories and default experiment, are public for the
/// FMI 3.0 XML of crate `fmi3`.)
pub struct Real(pub f64);

impl Serialize for Real {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&fmt_real(self.0))
    }
}

#[derive(Serialize)]
#[serde(rename = "fmiModelDescription")]
struct FmiModelDescription<'a> {
    #[serde(rename = "@fmiVersion")]
    fmi_version: &'a str,
    #[serde(rename = "@modelName")]
    model_name: &'a str,
    #[serde(rename = "@guid")]
    guid: &'a str,
    #[serde(rename = "@description")]
    description: &'a str,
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
    #[serde(rename = "@numberOfEventIndicators")]
    number_of_event_indicators: u32,
    #[serde(rename = "ModelExchange", skip_serializing_if = "Option::is_none")]
    model_exchange: Option<ModelExchangeEl<'a>>,
    #[serde(rename = "CoSimulation")]
    co_simulation: CoSimulation<'a>,
    #[serde(rename = "UnitDefinitions", skip_serializing_if = "Option::is_none")]
    unit_definitions: Option<UnitDefinitions<'a>>,
    #[serde(rename = "LogCategories", skip_serializing_if = "Option::is_none")]
    log_categories: Option<LogCategories<'a>>,
    #[serde(rename = "DefaultExperiment")]
    default_experiment: DefaultExperimentEl,
    #[serde(rename = "ModelVariables")]
    model_variables: ModelVariables<'a>,
    #[serde(rename = "ModelStructure")]
    model_structure: ModelStructure,
}

/// The Co-Simulation capabilities: what the generic FMI layer implements,
/// the same for every model built from it.
#[derive(Serialize)]
struct CoSimulation<'a> {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: &'a str,
    #[serde(rename = "@needsExecutionTool")]
    needs_execution_tool: bool,
    #[serde(rename = "@canHandleVariableCommunicationStepSize")]
    can_handle_variable_communication_step_size: bool,
    #[serde(rename = "@canInterpolateInputs")]
    can_interpolate_inputs: bool,
    #[serde(rename = "@maxOutputDerivativeOrder")]
    max_output_derivative_order: u32,
    #[serde(rename = "@canRunAsynchronuously")]
    can_run_asynchronuously: bool,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess")]
    can_be_instantiated_only_once_per_process: bool,
    #[serde(rename = "@canNotUseMemoryManagementFunctions")]
    can_not_use_memory_management_functions: bool,
    #[serde(rename = "@canGetAndSetFMUstate")]
    can_get_and_set_fmu_state: bool,
    #[serde(rename = "@canSerializeFMUstate")]
    can_serialize_fmu_state: bool,
    #[serde(rename = "@providesDirectionalDerivative")]
    provides_directional_derivative: bool,
}

/// The Model Exchange capabilities (what the generic FMI layer implements).
#[derive(Serialize)]
struct ModelExchangeEl<'a> {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: &'a str,
    #[serde(rename = "@needsExecutionTool")]
    needs_execution_tool: bool,
    #[serde(rename = "@completedIntegratorStepNotNeeded")]
    completed_integrator_step_not_needed: bool,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess")]
    can_be_instantiated_only_once_per_process: bool,
    #[serde(rename = "@canNotUseMemoryManagementFunctions")]
    can_not_use_memory_management_functions: bool,
    #[serde(rename = "@canGetAndSetFMUstate")]
    can_get_and_set_fmu_state: bool,
    #[serde(rename = "@canSerializeFMUstate")]
    can_serialize_fmu_state: bool,
    #[serde(rename = "@providesDirectionalDerivative")]
    provides_directional_derivative: bool,
}

#[derive(Serialize)]
pub struct UnitDefinitions<'a> {
    #[serde(rename = "Unit")]
    units: Vec<UnitEl<'a>>,
}

#[derive(Serialize)]
pub struct UnitEl<'a> {
    #[serde(rename = "@name")]
    name: &'a str,
    #[serde(rename = "BaseUnit")]
    base_unit: BaseUnit,
}

/// SI exponents; zero exponents are left out.
#[derive(Serialize)]
pub struct BaseUnit {
    #[serde(rename = "@kg", skip_serializing_if = "Option::is_none")]
    kg: Option<i32>,
    #[serde(rename = "@m", skip_serializing_if = "Option::is_none")]
    m: Option<i32>,
    #[serde(rename = "@s", skip_serializing_if = "Option::is_none")]
    s: Option<i32>,
    #[serde(rename = "@A", skip_serializing_if = "Option::is_none")]
    a: Option<i32>,
    #[serde(rename = "@rad", skip_serializing_if = "Option::is_none")]
    rad: Option<i32>,
}

#[derive(Serialize)]
pub struct LogCategories<'a> {
    #[serde(rename = "Category")]
    categories: Vec<Category<'a>>,
}

#[derive(Serialize)]
pub struct Category<'a> {
    #[serde(rename = "@name")]
    name: &'a str,
    #[serde(rename = "@description")]
    description: &'a str,
}

#[derive(Serialize)]
pub struct DefaultExperimentEl {
    #[serde(rename = "@startTime")]
    start_time: Real,
    #[serde(rename = "@stopTime")]
    stop_time: Real,
    #[serde(rename = "@tolerance", skip_serializing_if = "Option::is_none")]
    tolerance: Option<Real>,
    #[serde(rename = "@stepSize")]
    step_size: Real,
}

#[derive(Serialize)]
struct ModelVariables<'a> {
    #[serde(rename = "ScalarVariable")]
    variables: Vec<ScalarVariable<'a>>,
}

#[derive(Serialize)]
struct ScalarVariable<'a> {
    #[serde(rename = "@name")]
    name: &'a str,
    #[serde(rename = "@valueReference")]
    value_reference: u32,
    #[serde(rename = "@description", skip_serializing_if = "is_empty")]
    description: &'a str,
    #[serde(rename = "@causality")]
    causality: &'static str,
    #[serde(rename = "@variability")]
    variability: &'static str,
    #[serde(rename = "@initial", skip_serializing_if = "Option::is_none")]
    initial: Option<&'static str>,
    /// The type element: `<Real>`, `<Integer>`, `<Boolean>` or `<String>`.
    #[serde(rename = "$value")]
    ty: TypeEl<'a>,
}

#[derive(Serialize)]
enum TypeEl<'a> {
    Real {
        #[serde(rename = "@unit", skip_serializing_if = "Option::is_none")]
        unit: Option<&'a str>,
        #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
        min: Option<Real>,
        #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
        max: Option<Real>,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<Real>,
        #[serde(rename = "@derivative", skip_serializing_if = "Option::is_none")]
        derivative: Option<usize>,
    },
    Integer {
        #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
        min: Option<i32>,
        #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
        max: Option<i32>,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<i32>,
    },
    Boolean {
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<bool>,
    },
    String {
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<&'a str>,
    },
}

/// `dependencies` from the table's `depends` (absent: "depends on all
/// knowns").
#[derive(Serialize)]
struct ModelStructure {
    #[serde(rename = "Outputs", skip_serializing_if = "Option::is_none")]
    outputs: Option<Unknowns>,
    #[serde(rename = "Derivatives", skip_serializing_if = "Option::is_none")]
    derivatives: Option<Unknowns>,
    #[serde(rename = "InitialUnknowns", skip_serializing_if = "Option::is_none")]
    initial_unknowns: Option<Unknowns>,
}

#[derive(Serialize)]
struct Unknowns {
    #[serde(rename = "Unknown")]
    unknowns: Vec<Unknown>,
}

#[derive(Serialize)]
struct Unknown {
    #[serde(rename = "@index")]
    index: usize,
    #[serde(rename = "@dependencies", skip_serializing_if = "Option::is_none")]
    dependencies: Option<String>,
}

pub fn causality_str(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::CalculatedParameter => "calculatedParameter",
        Causality::Input => "input",
        Causality::Output => "output",
        Causality::Local => "local",
    }
}

pub fn variability_str(v: Variability) -> &'static str {
    match v {
        Variability::Constant => "constant",
        Variability::Fixed => "fixed",
        Variability::Tunable => "tunable",
        Variability::Discrete => "discrete",
        Variability::Continuous => "continuous",
    }
}

pub fn initial_str(i: Initial) -> &'static str {
    match i {
        Initial::Exact => "exact",
        Initial::Approx => "approx",
        Initial::Calculated => "calculated",
    }
}

fn is_empty(s: &&str) -> bool {
    s.is_empty()
}

fn nonzero(x: i32) -> Option<i32> {
    (x != 0).then_some(x)
}

/// `<UnitDefinitions>` of the units (None for none).
pub fn unit_definitions(units: &[Unit]) -> Option<UnitDefinitions<'_>> {
    (!units.is_empty()).then(|| UnitDefinitions {
        units: units
            .iter()
            .map(|u| UnitEl {
                name: u.name,
                base_unit: BaseUnit {
                    kg: nonzero(u.kg),
                    m: nonzero(u.m),
                    s: nonzero(u.s),
                    a: nonzero(u.a),
                    rad: nonzero(u.rad),
                },
            })
            .collect(),
    })
}

/// `<LogCategories>` (None for none).
pub fn log_categories<'a>(categories: &'a [(&'static str, &'static str)]) -> Option<LogCategories<'a>> {
    (!categories.is_empty()).then(|| LogCategories {
        categories: categories.iter().map(|(name, description)| Category { name, description }).collect(),
    })
}

/// `<DefaultExperiment>`.
pub fn default_experiment(de: &DefaultExperiment) -> DefaultExperimentEl {
    DefaultExperimentEl {
        start_time: Real(de.start_time),
        stop_time: Real(de.stop_time),
        tolerance: de.tolerance.map(Real),
        step_size: Real(de.step_size),
    }
}

fn unknowns(list: Vec<(usize, Option<Vec<usize>>)>) -> Option<Unknowns> {
    (!list.is_empty()).then(|| Unknowns {
        unknowns: list
            .into_iter()
            .map(|(index, deps)| Unknown {
                index,
                dependencies: deps.map(|d| d.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(" ")),
            })
            .collect(),
    })
}

impl ModelDescription {
    /// The description of a model, from its [`ModelInfo`].
    pub fn new(info: &ModelInfo) -> Self {
        ModelDescription {
            model_name: info.model_name,
            model_identifier: info.model_identifier,
            description: info.description,
            author: info.author,
            version: info.version,
            license: info.license,
            variables: info.variables.to_vec(),
            units: info.units.to_vec(),
            log_categories: info.log_categories.to_vec(),
            default_experiment: info.default_experiment,
            model_exchange: info.model_exchange,
            provides_directional_derivative: info.provides_directional_derivative,
        }
    }

    /// 1-based index (ModelVariables order) of the variable with this value
    /// reference (the tables' value references are unique across types).
    pub fn index_of(&self, vr: u32) -> Option<usize> {
        self.variables.iter().position(|v| v.value_reference == vr).map(|i| i + 1)
    }

    /// Is the variable with this value reference a continuous state (some
    /// row is its derivative)?
    pub fn is_state(&self, vr: u32) -> bool {
        self.variables.iter().any(|v| v.derivative_of == Some(vr))
    }

    /// 1-based indices of the derivatives (the `<Derivatives>` list: the
    /// order of the continuous-state vector).
    pub fn derivative_indices(&self) -> Vec<usize> {
        self.variables
            .iter()
            .enumerate()
            .filter(|(_, v)| v.derivative_of.is_some())
            .map(|(i, _)| i + 1)
            .collect()
    }

    /// Continuous-time dependencies (sorted 1-based indices of the inputs
    /// and states) of `v`: a state depends on itself; otherwise the inputs
    /// and states of its `depends` (`None` when it declares none).
    pub fn ct_dependencies(&self, v: &Variable) -> Option<Vec<usize>> {
        if self.is_state(v.value_reference) {
            return self.index_of(v.value_reference).map(|i| vec![i]);
        }
        let deps = v.depends?;
        let mut out: Vec<usize> = deps
            .iter()
            .filter_map(|&d| {
                let w = self.variables.iter().find(|w| w.value_reference == d)?;
                (w.causality == Causality::Input || self.is_state(d)).then(|| self.index_of(d)).flatten()
            })
            .collect();
        out.sort_unstable();
        out.dedup();
        Some(out)
    }

    /// Is `w` a known of Initialization Mode (an input, or a variable with
    /// initial = exact: parameters, states with exact start values)?
    fn known_at_init(w: &Variable) -> bool {
        w.causality == Causality::Input || effective_initial(w) == Some(Initial::Exact)
    }

    /// Initialization dependencies (sorted 1-based indices of the knowns of
    /// Initialization Mode) of `v`: its `depends` with every calculated
    /// state replaced by the dependencies of its start (`None` if any of
    /// them is undeclared).
    pub fn init_dependencies(&self, v: &Variable) -> Option<Vec<usize>> {
        let mut out = Vec::new();
        self.collect_init(v, &mut out, 0)?;
        out.sort_unstable();
        out.dedup();
        Some(out)
    }

    fn collect_init(&self, v: &Variable, out: &mut Vec<usize>, depth: usize) -> Option<()> {
        if depth > self.variables.len() {
            return None; // a cycle: no claim
        }
        for &d in v.depends? {
            let w = self.variables.iter().find(|w| w.value_reference == d)?;
            if Self::known_at_init(w) {
                out.push(self.index_of(d)?);
            } else if w.value_reference == v.value_reference {
                return None;
            } else {
                self.collect_init(w, out, depth + 1)?;
            }
        }
        Some(())
    }

    /// 1-based indices (ModelVariables order) of the outputs.
    pub fn output_indices(&self) -> Vec<usize> {
        self.variables
            .iter()
            .enumerate()
            .filter(|(_, v)| v.causality == Causality::Output)
            .map(|(i, _)| i + 1)
            .collect()
    }

    /// 1-based indices of the InitialUnknowns: outputs with initial
    /// approx/calculated, calculated parameters, and the continuous states and
    /// derivatives with initial approx/calculated, in index order.
    pub fn initial_unknown_indices(&self) -> Vec<usize> {
        self.variables
            .iter()
            .enumerate()
            .filter(|(_, v)| {
                let calc = matches!(effective_initial(v), Some(Initial::Approx) | Some(Initial::Calculated));
                match v.causality {
                    Causality::CalculatedParameter => true,
                    Causality::Output => calc,
                    _ => calc && (v.derivative_of.is_some() || self.is_state(v.value_reference)),
                }
            })
            .map(|(i, _)| i + 1)
            .collect()
    }

    fn schema<'a>(&'a self, guid: &'a str) -> FmiModelDescription<'a> {
        let de = &self.default_experiment;
        FmiModelDescription {
            fmi_version: "2.0",
            model_name: self.model_name,
            guid,
            description: self.description,
            author: self.author,
            version: self.version,
            license: self.license,
            generation_tool: format!(
                "fmi2_description {GENERATOR_VERSION} (Rust, generated from the variable table)"
            ),
            variable_naming_convention: "flat",
            number_of_event_indicators: self.model_exchange.map_or(0, |m| m.number_of_event_indicators),
            model_exchange: self.model_exchange.map(|_| ModelExchangeEl {
                model_identifier: self.model_identifier,
                needs_execution_tool: false,
                // Needed: the layer passes it to ModelExchange::completed_integrator_step,
                // which tells a model a point its importer's integrator stepped to from
                // one the importer set (the TrackedVehicle's rest projection needs that).
                completed_integrator_step_not_needed: false,
                can_be_instantiated_only_once_per_process: false,
                can_not_use_memory_management_functions: true,
                can_get_and_set_fmu_state: true,
                can_serialize_fmu_state: true,
                provides_directional_derivative: self.provides_directional_derivative,
            }),
            co_simulation: CoSimulation {
                model_identifier: self.model_identifier,
                needs_execution_tool: false,
                can_handle_variable_communication_step_size: true,
                can_interpolate_inputs: false,
                max_output_derivative_order: 0,
                can_run_asynchronuously: false,
                can_be_instantiated_only_once_per_process: false,
                can_not_use_memory_management_functions: true,
                can_get_and_set_fmu_state: true,
                can_serialize_fmu_state: true,
                provides_directional_derivative: self.provides_directional_derivative,
            },
            unit_definitions: unit_definitions(&self.units),
            log_categories: log_categories(&self.log_categories),
            default_experiment: default_experiment(de),
            model_variables: ModelVariables {
                variables: self
                    .variables
                    .iter()
                    .map(|v| ScalarVariable {
                        name: v.name,
                        value_reference: v.value_reference,
                        description: v.description,
                        causality: causality_str(v.causality),
                        variability: variability_str(v.variability),
                        initial: v.initial.map(initial_str),
                        ty: match v.kind {
                            Kind::Real { start, min, max, unit } => TypeEl::Real {
                                unit,
                                min: min.map(Real),
                                max: max.map(Real),
                                start: start.map(Real),
                                derivative: v.derivative_of.and_then(|s| self.index_of(s)),
                            },
                            Kind::Integer { start, min, max } => TypeEl::Integer { min, max, start },
                            Kind::Boolean { start } => TypeEl::Boolean { start },
                            Kind::String { start } => TypeEl::String { start },
                        },
                    })
                    .collect(),
            },
            model_structure: ModelStructure {
                outputs: unknowns(
                    self.output_indices().into_iter().map(|i| (i, self.ct_dependencies(&self.variables[i - 1]))).collect(),
                ),
                derivatives: unknowns(
                    self.derivative_indices()
                        .into_iter()
                        .map(|i| (i, self.ct_dependencies(&self.variables[i - 1])))
                        .collect(),
                ),
                initial_unknowns: unknowns(
                    self.initial_unknown_indices()
                        .into_iter()
                        .map(|i| (i, self.init_dependencies(&self.variables[i - 1])))
                        .collect(),
                ),
            },
        }
    }

    /// The XML with the given GUID string.
    pub fn render(&self, guid: &str) -> String {
        let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        let mut ser = quick_xml::se::Serializer::new(&mut s);
        ser.indent(' ', 2);
        self.schema(guid)
            .serialize(ser)
            .expect("the schema structs serialize to XML");
        s.push('\n');
        s
    }

    /// UUID v5 (braced) of the XML rendered with [`GUID_PLACEHOLDER`], in
    /// the namespace of the model identifier.
    pub fn guid(&self) -> String {
        let namespace = uuid::Uuid::new_v5(
            &uuid::Uuid::NAMESPACE_URL,
            format!("urn:fmi2:{}:modelDescription", self.model_identifier).as_bytes(),
        );
        let body = self.render(GUID_PLACEHOLDER);
        uuid::Uuid::new_v5(&namespace, body.as_bytes()).braced().to_string()
    }

    /// The complete XML, GUID filled in.
    pub fn xml(&self) -> String {
        self.render(&self.guid())
    }
}

/// For a model crate's build script: check the table against the FMI 2.0
/// rules (a violation fails the build, not the importer) and write
/// `$OUT_DIR/guid.rs`, the expression behind the model's `GUID` constant:
/// `include!(concat!(env!("OUT_DIR"), "/guid.rs"))`. A `#[used]` static keeps
/// the GUID's bytes in the binary whatever the optimiser does with the
/// constant, so that the packager finds exactly this table's GUID in it.
pub fn build_script_guid(info: &ModelInfo) {
    let md = ModelDescription::new(info);
    let problems = check_rules(&md);
    if !problems.is_empty() {
        panic!(
            "the variable table of {} breaks FMI 2.0 rules:\n  {}",
            info.model_name,
            problems.join("\n  ")
        );
    }
    let guid = md.guid();
    assert!(guid.is_ascii());
    let expr = format!(
        "{{ #[used] static GUID_IN_BINARY: [u8; {n}] = *b{guid:?}; {guid:?} }}",
        n = guid.len()
    );
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR: run from a build script"));
    std::fs::write(out.join("guid.rs"), expr).expect("write guid.rs");
}
