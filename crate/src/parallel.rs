//! Data parallelism for the passes over the samples: a map over independent work items (blocks
//! of samples) that runs on several threads natively and in order on one thread in
//! WebAssembly, where the page already runs the whole fit in a worker.
//!
//! The results come back in the order of the items, so every caller's sums are formed in the
//! same order whatever the number of threads: the output does not depend on the machine.
//! `MAGCOMP_THREADS` (1–16) overrides the number of threads; the default is the machine's
//! available parallelism.

/// The number of threads a pass may use.
pub fn threads() -> usize {
    if cfg!(target_arch = "wasm32") {
        return 1;
    }
    if let Some(n) = std::env::var("MAGCOMP_THREADS")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
    {
        return n.clamp(1, 16);
    }
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .min(16)
}

/// `items.iter().map(f).collect()`, with the items cut into contiguous runs, one per thread.
pub fn map<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let threads = threads().min(items.len());
    if threads <= 1 {
        return items.iter().map(f).collect();
    }
    let f = &f;
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let run = &items[t * items.len() / threads..(t + 1) * items.len() / threads];
                scope.spawn(move || run.iter().map(f).collect::<Vec<R>>())
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| match h.join() {
                Ok(v) => v,
                // A panic in a worker is a bug in the crate, never a property of the data; it
                // is passed on unchanged.
                Err(e) => std::panic::resume_unwind(e),
            })
            .collect()
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn keeps_the_order_of_the_items() {
        let items: Vec<usize> = (0..1000).collect();
        let out = super::map(&items, |&k| k * 2);
        assert_eq!(out, (0..1000).map(|k| k * 2).collect::<Vec<_>>());
        assert!(super::map(&[] as &[usize], |&k| k).is_empty());
    }
}
