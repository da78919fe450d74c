//! Feedthrough: a trivial FMI 2.0 Co-Simulation FMU built from the same
//! generic layer (crate `fmi2`) as the TrackedVehicle. Its outputs are
//! `gain * input + offset`; it has no state but time. It proves that the
//! layer is generic (its own variable table, GUID and log categories as the
//! trait's associated items, its exports from one macro call) and is the
//! honest baseline of the C-API benchmarks (the layer's cost with no physics).

use fmi2::model::unknown_value_reference;
use fmi2::{CoSimulation, Model, ModelError, ModelResult};
use model_description::feedthrough::{self as decl, Inputs, Outputs, Params, Routing, Vars, VarsMut};
use model_description::{BaseType, ModelInfo, Value, Variable};
use serde::{Deserialize, Serialize};

/// GUID of the modelDescription.xml this binary was built with.
pub const GUID: &str = include!(concat!(env!("OUT_DIR"), "/guid.rs"));

/// The model: inputs, parameters, time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "Saved", into = "Saved")]
pub struct Feedthrough {
    pub inputs: Inputs,
    pub params: Params,
    pub time: f64,
    pub initialized: bool,
}

#[derive(Serialize, Deserialize)]
struct Saved {
    inputs: Inputs,
    params: Params,
    time: f64,
    initialized: bool,
}

impl From<Feedthrough> for Saved {
    fn from(m: Feedthrough) -> Self {
        Saved { inputs: m.inputs, params: m.params, time: m.time, initialized: m.initialized }
    }
}

impl From<Saved> for Feedthrough {
    fn from(s: Saved) -> Self {
        Feedthrough { inputs: s.inputs, params: s.params, time: s.time, initialized: s.initialized }
    }
}

impl Feedthrough {
    /// The outputs at the current inputs and parameters.
    pub fn outputs(&self) -> Outputs {
        let p = &self.params;
        let (odd, even) = match p.routing {
            Routing::Straight => (self.inputs.u1, self.inputs.u2),
            Routing::Swapped => (self.inputs.u2, self.inputs.u1),
        };
        let (a, b) = if p.enabled {
            (p.gain * odd + p.offset, p.gain * even + p.offset)
        } else {
            (p.offset, p.offset)
        };
        Outputs { y1: a, y2: b, y3: a, y4: b, y5: a, y6: b, y7: a, y8: b, y9: a, y10: b, y11: a, y12: b, y13: a }
    }

    #[inline]
    fn get(&self, base: BaseType, vr: u32, outputs: &Outputs) -> ModelResult<Value> {
        Vars { inputs: &self.inputs, outputs, params: &self.params }
            .get(base, vr)
            .ok_or_else(|| unknown_value_reference(base, vr))
    }
}

impl Model for Feedthrough {
    const INFO: &'static ModelInfo = &decl::INFO;
    const GUID: &'static str = GUID;

    #[inline]
    fn lookup(base: BaseType, vr: u32) -> Option<&'static Variable> {
        decl::lookup(base, vr)
    }

    fn new() -> Self {
        Feedthrough { inputs: Inputs::default(), params: Params::default(), time: 0.0, initialized: false }
    }

    fn setup_experiment(&mut self, start_time: f64, _stop: Option<f64>, _tolerance: Option<f64>) {
        self.time = start_time;
    }

    fn exit_initialization(&mut self) -> ModelResult<()> {
        self.initialized = true;
        Ok(())
    }

    fn initialized(&self) -> bool {
        self.initialized
    }

    fn check_restored(&self) -> ModelResult<()> {
        self.inputs.check().map_err(ModelError::Error)?;
        self.params.check().map_err(ModelError::Error)?;
        if !self.time.is_finite() {
            return Err(ModelError::Error(format!("time = {} is not finite", self.time)));
        }
        Ok(())
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> ModelResult<()> {
        let outputs = self.outputs();
        let v = Vars { inputs: &self.inputs, outputs: &outputs, params: &self.params };
        for (o, &vr) in values.iter_mut().zip(vrs) {
            *o = v.get_real(vr).ok_or_else(|| unknown_value_reference(BaseType::Real, vr))?;
        }
        Ok(())
    }

    fn get_integer(&mut self, vr: u32) -> ModelResult<i32> {
        Ok(self.get(BaseType::Integer, vr, &Outputs::default())?.as_integer().unwrap_or(0))
    }

    fn get_boolean(&mut self, vr: u32) -> ModelResult<bool> {
        Ok(self.get(BaseType::Boolean, vr, &Outputs::default())?.as_boolean().unwrap_or(false))
    }

    fn store(&mut self, var: &'static Variable, value: Value) -> ModelResult<()> {
        let mut outputs = Outputs::default();
        let found = VarsMut { inputs: &mut self.inputs, outputs: &mut outputs, params: &mut self.params }
            .set(var.kind.base_type(), var.value_reference, value)
            .map_err(ModelError::Error)?;
        if found {
            Ok(())
        } else {
            Err(unknown_value_reference(var.kind.base_type(), var.value_reference))
        }
    }
}

impl CoSimulation for Feedthrough {
    fn do_step(&mut self, step: f64) -> ModelResult<()> {
        if !self.initialized {
            return Err(ModelError::Error("do_step before exit_initialization".into()));
        }
        self.time += step;
        Ok(())
    }
}

fmi2::export_fmi2!(crate::Feedthrough);

#[cfg(test)]
mod tests {
    use super::*;
    use model_description::feedthrough::vr;

    #[test]
    fn outputs_follow_inputs_and_parameters() {
        let mut m = Feedthrough::new();
        m.set_real(vr::U1, 2.0).unwrap();
        m.set_real(vr::U2, -3.0).unwrap();
        m.set_real(vr::GAIN, 10.0).unwrap();
        m.set_real(vr::OFFSET, 1.0).unwrap();
        let vrs: Vec<u32> = (10..=22).collect();
        let mut y = [0.0; 13];
        m.get_real(&vrs, &mut y).unwrap();
        assert_eq!(&y[..4], &[21.0, -29.0, 21.0, -29.0]);
        m.set_integer(vr::ROUTING, 1).unwrap();
        m.get_real(&vrs, &mut y).unwrap();
        assert_eq!(&y[..2], &[-29.0, 21.0]);
        m.set_boolean(vr::ENABLED, false).unwrap();
        m.get_real(&vrs, &mut y).unwrap();
        assert!(y.iter().all(|&v| v == 1.0));
        assert!(m.set_integer(vr::ROUTING, 2).is_err());
        assert!(m.set_real(vr::GAIN, 2e6).unwrap_err().message().contains("outside its declared range"));
        assert!(m.set_real(vr::Y1, 0.0).is_err());
    }

    #[test]
    fn state_round_trip() {
        let mut m = Feedthrough::new();
        m.set_real(vr::U1, 0.5).unwrap();
        m.exit_initialization().unwrap();
        m.do_step(0.25).unwrap();
        let mut blob = Vec::new();
        m.serialize_state(&mut blob);
        let mut r = Feedthrough::new();
        r.deserialize_state(&blob).unwrap();
        assert_eq!(r, m);
        blob[30] ^= 1;
        assert!(r.deserialize_state(&blob).is_err());
    }
}
