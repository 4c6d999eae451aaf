//! Where a camera library's panic stops.
//!
//! `kamera` panics when no camera is present or the device's pixel format is not one it decodes,
//! and `v4l` panics in a few places (a stream that cannot be stopped when dropped, a control of
//! a type it does not know). [`contain`] runs such a call, turns a panic into its message and
//! location, and keeps the panic hook from printing it: the caller reports a `CaptureError`
//! instead of a backtrace. This needs the default `panic = "unwind"`; a build with
//! `panic = "abort"` cannot contain anything.

use std::any::Any;
use std::cell::{Cell, RefCell};
use std::fmt;
use std::panic::{self, AssertUnwindSafe};
use std::sync::Once;

/// A panic that [`contain`] stopped.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct ContainedPanic {
    /// The panic's message (`called `Option::unwrap()` on a `None` value`).
    pub message: String,
    /// Where it was raised (`src/linux_v4l2/mod.rs:93:53`), when the hook saw it.
    pub location: Option<String>,
}

impl fmt::Display for ContainedPanic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.location {
            Some(location) => write!(f, "{} (at {location})", self.message),
            None => f.write_str(&self.message),
        }
    }
}

thread_local! {
    /// How many `contain` calls are running on this thread (they may nest).
    static DEPTH: Cell<usize> = const { Cell::new(0) };
    /// The location of the last panic raised inside `contain` on this thread.
    static LOCATION: RefCell<Option<String>> = const { RefCell::new(None) };
}

static QUIET_HOOK: Once = Once::new();

/// Runs `call`; a panic inside it is returned as a [`ContainedPanic`] and not printed.
///
/// Panics outside `contain`, on this or any other thread, still reach the hook that was
/// installed before the first call (the default hook prints them as usual).
pub(crate) fn contain<T>(call: impl FnOnce() -> T) -> Result<T, ContainedPanic> {
    install_quiet_hook();
    DEPTH.with(|depth| depth.set(depth.get() + 1));
    // The camera objects a panic may leave half-updated are dropped by the caller, never used
    // again, so asserting unwind safety is sound here.
    let outcome = panic::catch_unwind(AssertUnwindSafe(call));
    DEPTH.with(|depth| depth.set(depth.get() - 1));
    outcome.map_err(|payload| ContainedPanic {
        message: payload_message(payload.as_ref()),
        location: LOCATION.with(|location| location.borrow_mut().take()),
    })
}

/// Installs, once per process, a hook that records the location of a panic inside
/// [`contain`] and passes every other panic to the hook it replaces.
fn install_quiet_hook() {
    QUIET_HOOK.call_once(|| {
        let previous = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if DEPTH.with(Cell::get) > 0 {
                let location = info.location().map(ToString::to_string);
                LOCATION.with(|slot| *slot.borrow_mut() = location);
            } else {
                previous(info);
            }
        }));
    });
}

/// The text of a panic's payload (`panic!` with a literal gives `&str`, with arguments `String`).
fn payload_message(payload: &(dyn Any + Send)) -> String {
    if let Some(text) = payload.downcast_ref::<&str>() {
        (*text).to_owned()
    } else if let Some(text) = payload.downcast_ref::<String>() {
        text.clone()
    } else {
        "a panic without a message".to_owned()
    }
}

/// True when `/dev` has a `video*` node: the hardware-free tests of both backends check the
/// no-camera path only on a machine without one.
#[cfg(all(test, target_os = "linux"))]
pub(crate) fn machine_has_video_node() -> bool {
    std::fs::read_dir("/dev").is_ok_and(|entries| {
        entries
            .flatten()
            .any(|entry| entry.file_name().to_string_lossy().starts_with("video"))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_value_passes_through() {
        assert_eq!(contain(|| 6 * 7), Ok(42));
    }

    #[test]
    #[allow(clippy::panic, clippy::unwrap_used)]
    fn literal_formatted_and_unwrap_panics_give_their_messages_and_locations() {
        let literal = contain(|| -> u8 { panic!("invalid buffer pixelformat") }).unwrap_err();
        assert_eq!(literal.message, "invalid buffer pixelformat");
        let location = literal.location.as_deref().unwrap_or_default();
        assert!(location.contains("panic_boundary.rs"), "{location}");

        let code = 16;
        let formatted = contain(|| -> u8 { panic!("device busy: os error {code}") }).unwrap_err();
        assert_eq!(formatted.message, "device busy: os error 16");

        let none: Option<u8> = std::hint::black_box(None);
        let unwrap = contain(|| none.unwrap()).unwrap_err();
        assert_eq!(
            unwrap.message,
            "called `Option::unwrap()` on a `None` value"
        );
        assert!(unwrap.to_string().starts_with(&unwrap.message));
        assert!(unwrap.to_string().contains(" (at "), "{unwrap}");
    }

    #[test]
    fn a_payload_without_text_is_named_as_such() {
        let err = contain(|| -> u8 { panic::panic_any(7_u32) }).unwrap_err();
        assert_eq!(err.message, "a panic without a message");
    }

    #[test]
    #[allow(clippy::panic)]
    fn nested_boundaries_each_hold_their_own_panic() {
        let outer = contain(|| {
            let inner = contain(|| -> u8 { panic!("inner") });
            assert_eq!(inner.map_err(|p| p.message), Err("inner".to_owned()));
            // After the inner panic this thread is still inside the outer boundary.
            assert_eq!(DEPTH.with(Cell::get), 1);
            7
        });
        assert_eq!(outer, Ok(7));
        assert_eq!(DEPTH.with(Cell::get), 0);
    }
}
