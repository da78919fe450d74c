//! The live-instance set: every `fmi2Component` this library handed out and
//! has not freed, with the model type it belongs to. An exported function
//! looks its component up here before it dereferences it, so a stale
//! (freed), foreign or made-up pointer is an fmi2Error instead of a read of
//! freed memory (FMU states are checked the same way, per instance).
//!
//! Lookups take a read lock (instances on different threads do not wait for
//! each other) and a binary search; fmi2Instantiate and fmi2FreeInstance
//! take the write lock. The set is keyed by address and model type: a
//! pointer freed and then reused by a new instance of the same model is,
//! correctly, that live instance.
//!
//! Using an instance on two threads at once, or freeing it while another
//! thread uses it, is outside the standard ("one thread at a time per
//! instance") and not detected.

use std::any::TypeId;
use std::sync::RwLock;

/// Live instances, sorted by address (binary search; a handful of live
/// instances is the usual case, thousands are fine).
static LIVE: RwLock<Vec<(usize, TypeId)>> = RwLock::new(Vec::new());

/// Record a new instance.
pub fn insert<T: 'static>(p: *const T) {
    let mut v = LIVE.write().unwrap_or_else(|e| e.into_inner());
    let a = p as usize;
    let at = v.partition_point(|&(x, _)| x < a);
    // An address is live at most once (the allocator cannot hand out a live
    // block twice); replace a stale entry defensively.
    if v.get(at).is_some_and(|&(x, _)| x == a) {
        v[at].1 = TypeId::of::<T>();
    } else {
        v.insert(at, (a, TypeId::of::<T>()));
    }
}

/// Forget an instance; false if it was not live.
pub fn remove<T: 'static>(p: *const T) -> bool {
    let mut v = LIVE.write().unwrap_or_else(|e| e.into_inner());
    match v.binary_search_by_key(&(p as usize), |&(x, _)| x) {
        Ok(i) if v[i].1 == TypeId::of::<T>() => {
            v.remove(i);
            true
        }
        _ => false,
    }
}

/// Is `p` a live instance of type `T`?
#[inline]
pub fn is_live<T: 'static>(p: *const T) -> bool {
    let v = LIVE.read().unwrap_or_else(|e| e.into_inner());
    match v.binary_search_by_key(&(p as usize), |&(x, _)| x) {
        Ok(i) => v[i].1 == TypeId::of::<T>(),
        Err(_) => false,
    }
}

/// The live instance of type `T` at `p`, if `p` is one (NULL, freed or
/// foreign pointers give `None` without a read of their memory).
///
/// # Safety
/// Only one reference to the instance may be alive (FMI: one thread at a
/// time per instance).
#[inline]
pub unsafe fn live_mut<'a, T: 'static>(p: *mut std::ffi::c_void) -> Option<&'a mut T> {
    let p = p as *mut T;
    if p.is_null() || !is_live(p as *const T) {
        return None;
    }
    Some(&mut *p)
}

/// Number of live instances of all types (tests).
pub fn live_count() -> usize {
    LIVE.read().unwrap_or_else(|e| e.into_inner()).len()
}
