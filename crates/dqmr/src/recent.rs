//! The last few values built, kept by what they were built from: what a sweep or a batch of
//! episodes builds again for every run from the same inputs (a path's R*-tree, recovery-optimal's
//! TOPP grids) is built once. Kept values are immutable; a hit is a clone of the value built.

use std::sync::{Mutex, MutexGuard};

/// The last `N` values built, by key.
pub(crate) struct Recent<K, V, const N: usize> {
    kept: Mutex<Vec<(K, V)>>,
}

impl<K: PartialEq + Clone, V: Clone, const N: usize> Recent<K, V, N> {
    /// None kept yet.
    pub(crate) const fn new() -> Self {
        Recent { kept: Mutex::new(Vec::new()) }
    }

    /// The value kept for `key`, or the one `build` gives, then kept (the oldest dropped beyond
    /// `N`). `build` runs outside the lock: two threads may build one key at once, and the
    /// first one's is kept.
    pub(crate) fn get_or_build<E>(&self, key: &K, build: impl FnOnce() -> Result<V, E>) -> Result<V, E> {
        let find = |kept: &[(K, V)]| kept.iter().find(|(k, _)| k == key).map(|(_, v)| v.clone());
        if let Some(v) = find(&self.lock()) {
            return Ok(v);
        }
        let v = build()?;
        let mut kept = self.lock();
        if find(&kept).is_none() {
            if kept.len() == N {
                kept.remove(0);
            }
            kept.push((key.clone(), v.clone()));
        }
        Ok(v)
    }

    fn lock(&self) -> MutexGuard<'_, Vec<(K, V)>> {
        self.kept.lock().unwrap_or_else(|e| e.into_inner())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    #[test]
    fn a_key_met_again_is_not_built_again_and_the_oldest_goes_first() {
        let recent: Recent<u32, String, 2> = Recent::new();
        let builds = Cell::new(0);
        let get = |k: u32| {
            recent.get_or_build(&k, || {
                builds.set(builds.get() + 1);
                Ok::<_, ()>(format!("built {k}"))
            })
        };
        assert_eq!((get(1), get(2), get(1)), (Ok("built 1".into()), Ok("built 2".into()), Ok("built 1".into())));
        assert_eq!(builds.get(), 2);
        // A third key drops the oldest, 1; 2 is still kept.
        get(3).unwrap();
        get(2).unwrap();
        assert_eq!(builds.get(), 3);
        get(1).unwrap();
        assert_eq!(builds.get(), 4);
        // A failed build is not kept.
        assert_eq!(recent.get_or_build(&9, || Err::<String, _>("no")), Err("no"));
        assert_eq!(recent.get_or_build(&9, || Ok::<_, &str>("yes".into())), Ok("yes".into()));
    }
}
