//! The variables FMI 3.0 requires that the model's table does not have: the
//! independent variable `time` (every FMI 3.0 FMU declares exactly one) and
//! one Float64 per event indicator (FMI 3.0 lists event indicators by value
//! reference, `<EventIndicator>`). The layer owns them, at value references
//! the tables do not use (checked at compile time by `export_fmi3!`, and by
//! the XML rules): `time` at [`TIME`], the event indicators after it.

use fmi2::Model;
use fmi2_description::ModelInfo;

/// Value reference of `time`.
pub const TIME: u32 = 1_000_000;
/// Value reference of the first event indicator (`TIME + 1 + k` for the k-th).
pub const FIRST_EVENT_INDICATOR: u32 = TIME + 1;

/// A layer variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Special {
    Time,
    /// The k-th event indicator (0-based).
    EventIndicator(usize),
}

/// The layer variable of `vr` for model `M`, if it is one.
#[inline]
pub fn special<M: Model>(vr: u32) -> Option<Special> {
    special_of(M::INFO, vr)
}

#[inline]
pub fn special_of(info: &ModelInfo, vr: u32) -> Option<Special> {
    special_of_count(info.number_of_event_indicators(), vr)
}

/// The layer variable of `vr` for a model with `n` event indicators.
#[inline]
pub fn special_of_count(n: usize, vr: u32) -> Option<Special> {
    if vr == TIME {
        return Some(Special::Time);
    }
    let k = vr.checked_sub(FIRST_EVENT_INDICATOR)? as usize;
    (k < n).then_some(Special::EventIndicator(k))
}

/// No table variable uses a layer value reference (a `const fn`, for the
/// compile-time check of `export_fmi3!`).
pub const fn reserved_value_references_free(info: &ModelInfo) -> bool {
    let n = match info.model_exchange {
        Some(me) => me.number_of_event_indicators,
        None => 0,
    };
    let mut i = 0;
    while i < info.variables.len() {
        let vr = info.variables[i].value_reference;
        if vr >= TIME && vr - TIME <= n {
            return false;
        }
        i += 1;
    }
    true
}
