//! The FMU states an instance has handed out (fmi2FMUstate, fmi3FMUState):
//! boxed snapshots the importer holds by address. A pointer is dereferenced
//! only when it is one of this instance's live states (and still carries its
//! magic word), so a freed, foreign or made-up pointer is a message, never a
//! read of freed memory; the states the importer did not free are freed with
//! the instance. Shared by the FMI 2.0 and FMI 3.0 layers.

use std::ffi::c_void;
use std::marker::PhantomData;

/// A snapshot type whose live values carry a magic word.
pub trait Tagged {
    /// Does the magic word say "live"?
    fn is_tagged(&self) -> bool;
    /// Clear the magic word (before the memory is freed).
    fn untag(&mut self);
}

/// The live snapshots of one instance.
pub struct Snapshots<S: Tagged> {
    live: Vec<usize>,
    /// What the standard calls them in messages ("FMUstate", "FMUState").
    name: &'static str,
    _owns: PhantomData<Box<S>>,
}

impl<S: Tagged> Snapshots<S> {
    pub const fn new(name: &'static str) -> Self {
        Snapshots { live: Vec::new(), name, _owns: PhantomData }
    }

    /// Number of live snapshots.
    pub fn len(&self) -> usize {
        self.live.len()
    }

    pub fn is_empty(&self) -> bool {
        self.live.is_empty()
    }

    /// The snapshot behind `p`, if it is one of these; else a message.
    ///
    /// # Safety
    /// The caller must not hold another reference to the same snapshot.
    pub unsafe fn get<'a>(&self, p: *mut c_void) -> Result<&'a mut S, String> {
        if p.is_null() {
            return Err(format!("{} is NULL", self.name));
        }
        if !self.live.contains(&(p as usize)) {
            return Err(format!(
                "{} is not a live FMU state of this instance (freed, or from another instance or FMU)",
                self.name
            ));
        }
        let s = &mut *(p as *mut S);
        if !s.is_tagged() {
            return Err(format!("{} is not a live FMU state of this FMU (freed or foreign pointer)", self.name));
        }
        Ok(s)
    }

    /// Keep `s` and write its address into `*slot`.
    ///
    /// # Safety
    /// `slot` must be valid for writes.
    pub unsafe fn store(&mut self, slot: *mut *mut c_void, s: S) {
        let p = Box::into_raw(Box::new(s));
        self.live.push(p as usize);
        *slot = p as *mut c_void;
    }

    /// fmi2GetFMUstate / fmi3GetFMUState: `*slot` NULL: a new snapshot
    /// (`make`); else one of these, brought up to date in place (`update`,
    /// no allocation).
    ///
    /// # Safety
    /// `slot` must be NULL or valid for reads and writes.
    pub unsafe fn save(
        &mut self,
        slot: *mut *mut c_void,
        make: impl FnOnce() -> S,
        update: impl FnOnce(&mut S),
    ) -> Result<(), String> {
        if slot.is_null() {
            return Err(format!("{} is NULL", self.name));
        }
        if (*slot).is_null() {
            self.store(slot, make());
        } else {
            update(self.get(*slot)?);
        }
        Ok(())
    }

    /// fmi2FreeFMUstate / fmi3FreeFMUState: free `*slot` (a NULL one is
    /// nothing to free) and set it to NULL.
    ///
    /// # Safety
    /// `slot` must be NULL or valid for reads and writes.
    pub unsafe fn release(&mut self, slot: *mut *mut c_void) -> Result<(), String> {
        if slot.is_null() {
            return Err(format!("{} is NULL", self.name));
        }
        if (*slot).is_null() {
            return Ok(());
        }
        self.get(*slot)?;
        self.free(*slot);
        *slot = std::ptr::null_mut();
        Ok(())
    }

    /// Free a live snapshot.
    ///
    /// # Safety
    /// `p` must be live ([`Snapshots::get`] succeeded for it).
    pub unsafe fn free(&mut self, p: *mut c_void) {
        self.live.retain(|&q| q != p as usize);
        let mut b = Box::from_raw(p as *mut S);
        b.untag();
        drop(b);
    }
}

impl<S: Tagged> Drop for Snapshots<S> {
    /// The snapshots the importer did not free.
    fn drop(&mut self) {
        for p in std::mem::take(&mut self.live) {
            // SAFETY: every entry was boxed by `store` and is live.
            unsafe { drop(Box::from_raw(p as *mut S)) };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct S(u64, u32);
    impl Tagged for S {
        fn is_tagged(&self) -> bool {
            self.0 == 7
        }
        fn untag(&mut self) {
            unsafe { std::ptr::write_volatile(&mut self.0, 0) };
        }
    }

    #[test]
    fn only_live_snapshots_are_read() {
        let mut all = Snapshots::<S>::new("FMUState");
        let mut p: *mut c_void = std::ptr::null_mut();
        unsafe {
            all.store(&mut p, S(7, 42));
            assert_eq!(all.get(p).unwrap().1, 42);
            assert_eq!(all.len(), 1);
            let mut other = S(7, 1);
            let e = all.get(&mut other as *mut S as *mut c_void).err().unwrap();
            assert!(e.starts_with("FMUState is not a live FMU state of this instance"), "{e}");
            assert_eq!(all.get(std::ptr::null_mut()).err().unwrap(), "FMUState is NULL");
            all.free(p);
            assert!(all.is_empty());
            assert!(all.get(p).is_err());
            let mut q: *mut c_void = std::ptr::null_mut();
            all.store(&mut q, S(7, 2));
        }
        // Dropped with one left: freed (valgrind and the allocator's checks see it).
    }
}
