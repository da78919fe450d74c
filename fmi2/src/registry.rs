//! The live-instance set: every `fmi2Component` this library handed out and
//! has not freed, with the model type it belongs to. An exported function
//! looks its component up here before it dereferences it, so a stale
//! (freed), foreign or made-up pointer is an fmi2Error instead of a read of
//! freed memory (FMU states are checked the same way, per instance).
//!
//! Lookups take a read lock (instances on different threads do not wait for
//! each other); fmi2Instantiate and fmi2FreeInstance take the write lock. The
//! set is keyed by address: a pointer freed and then reused by a new
//! instance of the same model is, correctly, that live instance.
//!
//! Using an instance on two threads at once, or freeing it while another
//! thread uses it, is outside the standard ("one thread at a time per
//! instance") and not detected.

use std::any::TypeId;
use std::collections::HashSet;
use std::hash::{BuildHasherDefault, Hasher};
use std::sync::RwLock;

/// A hasher for addresses: a multiplicative mix (the set only ever holds
/// this library's pointers; no denial-of-service concern).
#[derive(Default)]
pub struct AddrHasher(u64);

impl Hasher for AddrHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(8) ^ b as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        }
    }
    fn write_usize(&mut self, x: usize) {
        self.0 = (self.0 ^ x as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }
    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0 ^ x).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }
}

type Set = HashSet<(usize, TypeId), BuildHasherDefault<AddrHasher>>;

static LIVE: RwLock<Option<Set>> = RwLock::new(None);

fn key<T: 'static>(p: *const T) -> (usize, TypeId) {
    (p as usize, TypeId::of::<T>())
}

/// Record a new instance.
pub fn insert<T: 'static>(p: *const T) {
    let mut g = LIVE.write().unwrap_or_else(|e| e.into_inner());
    g.get_or_insert_with(Set::default).insert(key(p));
}

/// Forget an instance; false if it was not live.
pub fn remove<T: 'static>(p: *const T) -> bool {
    let mut g = LIVE.write().unwrap_or_else(|e| e.into_inner());
    g.as_mut().is_some_and(|s| s.remove(&key(p)))
}

/// Is `p` a live instance of type `T`?
#[inline]
pub fn is_live<T: 'static>(p: *const T) -> bool {
    let g = LIVE.read().unwrap_or_else(|e| e.into_inner());
    g.as_ref().is_some_and(|s| s.contains(&key(p)))
}

/// Number of live instances of all types (tests).
pub fn live_count() -> usize {
    let g = LIVE.read().unwrap_or_else(|e| e.into_inner());
    g.as_ref().map_or(0, |s| s.len())
}
