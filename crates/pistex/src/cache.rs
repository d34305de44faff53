//! The process-wide caches (noise tiles, leakage matrices): one bounded policy for both.

use std::sync::{Mutex, PoisonError};

/// A small least-recently-used cache behind a mutex, usable as a `static`.
///
/// Values are computed outside the lock (two threads may compute the same entry; the first stored
/// wins), and a lock poisoned by a panicking thread is used as it is: every entry is a complete,
/// immutable value, so nothing can be half-written.
pub(crate) struct Cache<K, V> {
    capacity: usize,
    /// Entries with the tick of their last use.
    entries: Mutex<Entries<K, V>>,
}

struct Entries<K, V> {
    tick: u64,
    items: Vec<(K, V, u64)>,
}

impl<K: PartialEq, V: Clone> Cache<K, V> {
    /// An empty cache that keeps the `capacity` most recently used entries.
    pub(crate) const fn new(capacity: usize) -> Self {
        Self {
            capacity,
            entries: Mutex::new(Entries {
                tick: 0,
                items: Vec::new(),
            }),
        }
    }

    /// The value of `key`, computed by `make` (and kept) if it is not cached.
    ///
    /// # Errors
    /// `make`'s error; nothing is cached then.
    pub(crate) fn get_or_try_insert<E>(
        &self,
        key: K,
        make: impl FnOnce() -> Result<V, E>,
    ) -> Result<V, E> {
        if let Some(v) = self.get(&key) {
            return Ok(v);
        }
        let value = make()?;
        let mut e = self.entries.lock().unwrap_or_else(PoisonError::into_inner);
        e.tick += 1;
        let tick = e.tick;
        if let Some(item) = e.items.iter_mut().find(|(k, ..)| *k == key) {
            item.2 = tick;
            return Ok(item.1.clone());
        }
        if e.items.len() >= self.capacity {
            let oldest = e
                .items
                .iter()
                .enumerate()
                .min_by_key(|(_, (.., t))| *t)
                .map(|(i, _)| i);
            if let Some(i) = oldest {
                e.items.swap_remove(i);
            }
        }
        if self.capacity > 0 {
            e.items.push((key, value.clone(), tick));
        }
        Ok(value)
    }

    fn get(&self, key: &K) -> Option<V> {
        let mut e = self.entries.lock().unwrap_or_else(PoisonError::into_inner);
        e.tick += 1;
        let tick = e.tick;
        e.items.iter_mut().find(|(k, ..)| k == key).map(|item| {
            item.2 = tick;
            item.1.clone()
        })
    }

    /// Number of cached entries.
    #[cfg(test)]
    fn len(&self) -> usize {
        self.entries
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .items
            .len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_most_recently_used_entries() {
        let cache: Cache<u32, u32> = Cache::new(3);
        let mut calls = 0;
        let get = |k: u32, calls: &mut u32| {
            cache
                .get_or_try_insert::<()>(k, || {
                    *calls += 1;
                    Ok(k * 10)
                })
                .expect("infallible")
        };
        for k in [1, 2, 3] {
            assert_eq!(get(k, &mut calls), k * 10, "value of {k}");
        }
        assert_eq!(get(1, &mut calls), 10, "cached");
        assert_eq!(calls, 3, "1 was cached");
        // 2 is now the least recently used: inserting 4 evicts it, not 1.
        get(4, &mut calls);
        assert_eq!(cache.len(), 3, "bounded");
        get(1, &mut calls);
        assert_eq!(calls, 4, "1 survived the eviction");
        get(2, &mut calls);
        assert_eq!(calls, 5, "2 was evicted");
    }

    #[test]
    fn errors_are_not_cached() {
        let cache: Cache<u32, u32> = Cache::new(2);
        assert!(
            cache.get_or_try_insert(1, || Err("no")).is_err(),
            "error passed on"
        );
        assert_eq!(
            cache.get_or_try_insert::<&str>(1, || Ok(7)),
            Ok(7),
            "then computed"
        );
    }
}
