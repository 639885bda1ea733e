//! The pre-shared key of the rig protocol (`docs/protocol.md` §6): read
//! from a file that only its owner may read, its whole content the key.

use crate::Failure;
use hilc_runtime::rig::protocol::{Key, MIN_KEY_LEN};
use std::path::Path;

/// The longest key file read: far more than a key needs.
const MAX_KEY_FILE: u64 = 64 * 1024;

/// Reads the key in `path`: a regular file, neither readable nor writable
/// by its group or others, of at least [`MIN_KEY_LEN`] bytes (all of them
/// the key, a trailing newline included).
pub fn read_key(path: &Path) -> Result<Key, Failure> {
    let shown = path.display();
    let make = format!("head -c 32 /dev/urandom > {shown} && chmod 600 {shown}");
    let meta = std::fs::metadata(path).map_err(|e| {
        Failure::usage(format!(
            "error: cannot read the key file `{shown}`: {e}\n  = hint: make one with `{make}` and give the rig the same file"
        ))
    })?;
    if !meta.is_file() {
        return Err(Failure::usage(format!(
            "error: the key file `{shown}` is not a regular file\n  = hint: make one with `{make}`"
        )));
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = meta.permissions().mode() & 0o777;
        if mode & 0o077 != 0 {
            return Err(Failure::usage(format!(
                "error: the key file `{shown}` is open to its group or others (mode {mode:03o}): anyone who can read it can command the rig\n  = hint: `chmod 600 {shown}`"
            )));
        }
    }
    if meta.len() > MAX_KEY_FILE {
        return Err(Failure::usage(format!(
            "error: the key file `{shown}` has {} bytes, expected at most {MAX_KEY_FILE}\n  = hint: make one with `{make}`",
            meta.len()
        )));
    }
    let bytes = std::fs::read(path).map_err(|e| {
        Failure::usage(format!(
            "error: cannot read the key file `{shown}`: {e}\n  = hint: check that it is readable by this user"
        ))
    })?;
    if bytes.len() < MIN_KEY_LEN {
        return Err(Failure::usage(format!(
            "error: the key in `{shown}` has {} bytes, expected at least {MIN_KEY_LEN}\n  = hint: make one with `{make}`",
            bytes.len()
        )));
    }
    Key::new(&bytes).map_err(|e| Failure::usage(format!("error: key file `{shown}`: {e}")))
}
