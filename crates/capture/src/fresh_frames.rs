//! Frames exposed after they were asked for, not before.
//!
//! A streaming driver fills the buffers queued to it as frames arrive, whether or not anyone
//! asks; once they are full it drops new frames. After a pause (the operator moving the jig),
//! the first buffers a stream returns were therefore exposed before the pause ended, with the
//! target still at its last position. A backend restarts its stream when its last frame was
//! returned more than [`IDLE_RESTART`] before the next request: the restart discards the
//! queued buffers, so every frame after it is exposed after the request. A tight loop of grabs
//! (averaging N frames) never pauses that long and keeps streaming.

use std::time::{Duration, Instant};

/// A pause between two grabs after which the queued frames are taken as stale.
pub(crate) const IDLE_RESTART: Duration = Duration::from_millis(500);

/// When a stream last returned a frame.
#[derive(Debug, Default)]
pub(crate) struct IdleWatch {
    last_frame: Option<Instant>,
}

impl IdleWatch {
    /// True when a frame was returned before, more than [`IDLE_RESTART`] before `now`.
    pub(crate) fn is_stale_at(&self, now: Instant) -> bool {
        self.last_frame
            .is_some_and(|last| now.saturating_duration_since(last) > IDLE_RESTART)
    }

    /// Records that a frame was returned at `now`.
    pub(crate) fn frame_returned_at(&mut self, now: Instant) {
        self.last_frame = Some(now);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stream_is_stale_only_after_a_pause_longer_than_the_limit() {
        let start = Instant::now();
        let mut watch = IdleWatch::default();
        // The first grab starts the stream anyway: nothing to restart.
        assert!(!watch.is_stale_at(start + 10 * IDLE_RESTART));
        watch.frame_returned_at(start);
        assert!(!watch.is_stale_at(start + IDLE_RESTART));
        assert!(watch.is_stale_at(start + IDLE_RESTART + Duration::from_millis(1)));
        // A clock read before the last frame (another thread's `now`) is no pause.
        watch.frame_returned_at(start + IDLE_RESTART);
        assert!(!watch.is_stale_at(start));
    }
}
