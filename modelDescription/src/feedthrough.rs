//! The Feedthrough FMU's variables: a trivial model built from the same FMI
//! layer as the TrackedVehicle (the proof that the layer is generic, and the
//! C-API benchmarks' baseline). Two inputs, thirteen outputs (the shape of the
//! TrackedVehicle's control loop), parameters of every base type.

use fmi2_description::{declare_variables, fmi_enum, DefaultExperiment, ModelInfo, Unit};

fmi_enum! {
    /// Which input feeds the odd outputs (`routing`).
    pub enum Routing {
        /// y1, y3, ... follow u1; y2, y4, ... follow u2.
        Straight = 0,
        /// y1, y3, ... follow u2; y2, y4, ... follow u1.
        Swapped = 1,
    }
}

declare_variables! {
    /// The two inputs.
    inputs: pub struct Inputs(input, continuous, default) {
        u1: f64 = 0.0 => "u1" @ U1 = 0, "First input", unit "1";
        u2: f64 = 0.0 => "u2" @ U2 = 1, "Second input", unit "1";
    }

    /// The thirteen outputs: gain * input + offset.
    outputs: pub struct Outputs(output, continuous, calculated) {
        y1: f64 => "y1" @ Y1 = 10, "gain * u1 + offset (u2 when routing = 1)", unit "1";
        y2: f64 => "y2" @ Y2 = 11, "gain * u2 + offset (u1 when routing = 1)", unit "1";
        y3: f64 => "y3" @ Y3 = 12, "Like y1", unit "1";
        y4: f64 => "y4" @ Y4 = 13, "Like y2", unit "1";
        y5: f64 => "y5" @ Y5 = 14, "Like y1", unit "1";
        y6: f64 => "y6" @ Y6 = 15, "Like y2", unit "1";
        y7: f64 => "y7" @ Y7 = 16, "Like y1", unit "1";
        y8: f64 => "y8" @ Y8 = 17, "Like y2", unit "1";
        y9: f64 => "y9" @ Y9 = 18, "Like y1", unit "1";
        y10: f64 => "y10" @ Y10 = 19, "Like y2", unit "1";
        y11: f64 => "y11" @ Y11 = 20, "Like y1", unit "1";
        y12: f64 => "y12" @ Y12 = 21, "Like y2", unit "1";
        y13: f64 => "y13" @ Y13 = 22, "Like y1", unit "1";
    }

    /// Parameters of every base type.
    params: pub struct Params(parameter, fixed, exact) {
        gain: f64 = 1.0 => "gain" @ GAIN = 100, "Factor from inputs to outputs", unit "1", min -1e6, max 1e6;
        offset: f64 = 0.0 => "offset" @ OFFSET = 101, "Added to every output", unit "1", min -1e6, max 1e6;
        routing: Routing = Routing::Straight => "routing" @ ROUTING = 200,
            "0: odd outputs follow u1, even ones u2; 1: swapped";
        enabled: bool = true => "enabled" @ ENABLED = 300, "false: every output is the offset";
    }
}

pub const UNITS: &[Unit] = &[Unit { name: "1", kg: 0, m: 0, s: 0, rad: 0, a: 0 }];

pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    ("logEvents", "Initialization"),
    ("logStatusWarning", "Warnings"),
    ("logStatusError", "Errors: illegal call sequences, bad arguments, bad values"),
    ("logAll", "Every call into the FMU"),
];

pub const INFO: ModelInfo = ModelInfo {
    model_name: "Feedthrough",
    model_identifier: "Feedthrough",
    description: "Trivial FMU: outputs are gain * input + offset (built from the TrackedVehicle's FMI layer)",
    author: "TrackedVehicle FMU project",
    version: env!("CARGO_PKG_VERSION"),
    license: "MIT",
    variables: VARIABLES,
    units: UNITS,
    log_categories: LOG_CATEGORIES,
    default_experiment: DefaultExperiment { start_time: 0.0, stop_time: 10.0, tolerance: None, step_size: 0.01 },
    // Co-Simulation only, no directional derivatives.
    model_exchange: None,
    provides_directional_derivative: false,
};
