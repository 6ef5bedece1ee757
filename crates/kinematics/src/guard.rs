//! The one place where a dependency's panic is contained: parsers of outside files (the URDF parser, the mesh
//! loader) run inside [`contain_panic`], so a malformed file that trips an assertion in a dependency becomes the
//! usual error naming the file instead of a crash.
//!
//! The first call installs a process-wide panic hook that stays silent for panics raised inside
//! `contain_panic` (on the same thread) and forwards every other panic to the hook that was installed before, so
//! panics elsewhere still print (and a fuzzer's abort-on-panic hook still fires) as before.

use std::cell::Cell;
use std::panic::{self, AssertUnwindSafe};
use std::sync::Once;

thread_local! {
    static CONTAINED: Cell<u32> = const { Cell::new(0) };
}

static HOOK: Once = Once::new();

/// Runs `f`; a panic inside it is caught and returned as its message (`Err`), without printing anything.
/// Only for code that does not leave shared state half-updated (pure parsers).
pub fn contain_panic<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    HOOK.call_once(|| {
        let previous = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if CONTAINED.with(Cell::get) == 0 {
                previous(info);
            }
        }));
    });
    CONTAINED.with(|c| c.set(c.get() + 1));
    let result = panic::catch_unwind(AssertUnwindSafe(f));
    CONTAINED.with(|c| c.set(c.get() - 1));
    result.map_err(|payload| {
        payload
            .downcast_ref::<&str>()
            .map(|s| (*s).to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic without a message".to_string())
    })
}

#[cfg(test)]
mod tests {
    use super::contain_panic;

    #[test]
    fn a_panic_becomes_its_message() {
        let r: Result<(), String> = contain_panic(|| panic!("boom {}", 7));
        assert_eq!(r, Err("boom 7".to_string()));
        assert_eq!(contain_panic(|| 3), Ok(3));
        // Nested containment keeps the outer one silent too.
        let nested = contain_panic(|| contain_panic(|| -> u8 { panic!("inner") }));
        assert_eq!(nested, Ok(Err("inner".to_string())));
    }
}
