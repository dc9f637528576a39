//! Host/device overlap for chunked integration: the host prepares chunk k+1 (linear analysis,
//! batch assembly) on a thread of its own while the backend integrates chunk k, one chunk
//! ahead, so a GPU is not left idle while the CPU builds its next batch. The per-chunk
//! timings say which side bounds a run.

use std::time::Instant;

use anyhow::Result;
use serde::Serialize;

/// Where one chunk's time went (s).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct ChunkTiming {
    pub cells: usize,
    /// Variants integrated (cells that could be).
    pub variants: usize,
    /// Host time preparing the chunk (overlapped with the previous chunk's integration).
    pub prepare_s: f64,
    /// Time the backend waited for the chunk to be prepared: the host is the bottleneck where
    /// this is large.
    pub stall_s: f64,
    /// Wall time of the backend's integration, transfers and host waits included.
    pub integrate_s: f64,
    /// The device's own integration time, where it measures it (GPU timestamp queries).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub device_s: Option<f64>,
}

/// Run `prepare` over `items` on a producer thread, one item ahead of `consume`, which gets
/// each prepared item in order with its preparation time and the time it waited for it.
/// An error on either side stops both and is returned; a panic is propagated.
pub fn pipelined<I, P>(
    items: Vec<I>,
    prepare: impl Fn(I) -> Result<P> + Sync,
    mut consume: impl FnMut(P, f64, f64) -> Result<()>,
) -> Result<()>
where
    I: Send,
    P: Send,
{
    std::thread::scope(|s| {
        // A rendezvous channel: the producer prepares the next item while the consumer works
        // on this one, and blocks until it is taken, so at most two are alive.
        let (tx, rx) = std::sync::mpsc::sync_channel::<Result<(P, f64)>>(0);
        let prepare = &prepare;
        let producer = s.spawn(move || {
            for item in items {
                let t = Instant::now();
                let r = prepare(item).map(|p| (p, t.elapsed().as_secs_f64()));
                let failed = r.is_err();
                if tx.send(r).is_err() || failed {
                    break;
                }
            }
        });
        let mut result = Ok(());
        loop {
            let t = Instant::now();
            let Ok(next) = rx.recv() else { break };
            let stall = t.elapsed().as_secs_f64();
            if let Err(e) = next.and_then(|(p, prep)| consume(p, prep, stall)) {
                result = Err(e);
                break;
            }
        }
        // Unblocks a producer waiting to hand over its next item.
        drop(rx);
        if let Err(panic) = producer.join() {
            std::panic::resume_unwind(panic);
        }
        result
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn consumes_every_item_in_order() {
        let mut seen = Vec::new();
        pipelined(
            (0..100).collect(),
            |i: i32| Ok(i * 2),
            |p, prep, stall| {
                assert!(prep >= 0.0 && stall >= 0.0);
                seen.push(p);
                Ok(())
            },
        )
        .unwrap();
        assert_eq!(seen, (0..100).map(|i| i * 2).collect::<Vec<_>>());
    }

    #[test]
    fn an_error_on_either_side_stops_both() {
        let prepared = std::sync::atomic::AtomicUsize::new(0);
        let e = pipelined(
            (0..1000).collect(),
            |i: usize| {
                prepared.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                if i == 5 {
                    anyhow::bail!("prepare {i}")
                }
                Ok(i)
            },
            |_, _, _| Ok(()),
        )
        .unwrap_err();
        assert_eq!(e.to_string(), "prepare 5");
        assert_eq!(prepared.load(std::sync::atomic::Ordering::SeqCst), 6);
        let prepared = std::sync::atomic::AtomicUsize::new(0);
        let e = pipelined(
            (0..1000).collect(),
            |i: usize| {
                prepared.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                Ok(i)
            },
            |i, _, _| if i == 3 { anyhow::bail!("consume {i}") } else { Ok(()) },
        )
        .unwrap_err();
        assert_eq!(e.to_string(), "consume 3");
        // The producer is at most one item ahead (plus the one it was preparing).
        assert!(prepared.load(std::sync::atomic::Ordering::SeqCst) <= 6);
    }
}
