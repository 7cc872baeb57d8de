//! The content-addressed set-up cache (`--cache DIR`, `REGOLITH_CACHE`): what a run builds
//! before its first frame and every process would otherwise build again (today the per-face
//! shaped surface of a procedural body, its tree, the per-face horizons and the auto exposure), stored once under a key that hashes every input of the build and the program's
//! version, and read back only after its checksum is verified.
//!
//! Layout: `DIR/v1/KIND/KEY.bin`, KEY 64 hex digits. An entry is a small header, the payload and
//! the SHA-256 of both (all little-endian, see [`encode_entry`]): a hand-written format, since
//! the payloads are flat arrays of numbers and a serde format crate would add a dependency and
//! a second definition of the same bytes. Entries are written aside and renamed into place
//! ([`frame_writer::write_atomic`]), so concurrent shards writing the same key each publish a
//! complete, identical file and a reader never sees half of one. A corrupt or truncated entry is
//! reported, rebuilt and replaced, never used. The directory is kept under a size
//! ([`MAX_BYTES_VAR`], default [`DEFAULT_MAX_BYTES`]) by removing the least recently used
//! entries; deleting it is always safe.

use std::path::{Path, PathBuf};
use std::time::SystemTime;

use crate::hash::{ContentHash, hex, sha256};
use crate::output::frame_writer;

/// The environment variable naming the cache folder (`off` turns the cache off).
pub const CACHE_VAR: &str = "REGOLITH_CACHE";
/// The environment variable bounding the cache folder's size, MiB.
pub const MAX_BYTES_VAR: &str = "REGOLITH_CACHE_MAX_MB";
/// Default bound on the cache folder's size: 2 GiB (Bennu's horizons take 0.8 MB).
pub const DEFAULT_MAX_BYTES: u64 = 2 << 30;
/// The entry format's version: the folder layout and the header below. Part of every path, so
/// a program with another format never reads these entries.
pub const FORMAT_VERSION: u32 = 1;
const MAGIC: &[u8; 8] = b"RGLCACHE";
/// magic, format version, kind, key, payload length.
const HEADER_BYTES: usize = 8 + 4 + 4 + 32 + 8;

/// What the cache holds: a closed set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntryKind {
    /// Per-face horizons of a body ([`crate::accel::horizon::Horizons`]).
    Horizons,
    /// A procedural body's refined, displaced surface ([`crate::body::Shaped`]).
    Surface,
    /// The tree over a body's surface ([`crate::accel::blas::MeshBvh`]).
    Tree,
    /// The auto exposure of a sequence ([`crate::imaging::ExposureInfo`], as JSON): every
    /// shard of a run previews the same frames to find it.
    Exposure,
}

impl EntryKind {
    pub fn name(self) -> &'static str {
        match self {
            EntryKind::Horizons => "horizons",
            EntryKind::Exposure => "exposure",
            EntryKind::Surface => "surface",
            EntryKind::Tree => "tree",
        }
    }

    fn tag(self) -> u32 {
        match self {
            EntryKind::Horizons => 1,
            EntryKind::Exposure => 2,
            EntryKind::Surface => 3,
            EntryKind::Tree => 4,
        }
    }
}

/// Where the set-up cache lives, or that there is none.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum SetupCache {
    /// Nothing read, nothing written (the library's default, and `--no-cache`).
    #[default]
    Off,
    /// The cache folder.
    Dir(PathBuf),
}

/// What the cache did for one piece of the set-up (said on the run's first line).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CacheUse {
    /// Not built at all (e.g. no horizons for this run).
    NotNeeded,
    /// Built, with the cache off.
    Built,
    /// Read from the entry at this path.
    Hit(PathBuf),
    /// Not there: built and stored at this path.
    Stored(PathBuf),
    /// The entry at this path was unusable (why): built again and replaced.
    Replaced(PathBuf, String),
}

impl CacheUse {
    /// A few words for the run's log.
    pub fn describe(&self) -> String {
        match self {
            CacheUse::NotNeeded => "not used".into(),
            CacheUse::Built => "built (cache off)".into(),
            CacheUse::Hit(p) => format!("read from the cache ({})", p.display()),
            CacheUse::Stored(p) => format!("built and cached ({})", p.display()),
            CacheUse::Replaced(p, why) => format!("rebuilt, the cached entry was {why} ({})", p.display()),
        }
    }
}

impl SetupCache {
    /// The cache of a command line: `--no-cache` first, then `--cache DIR`, then
    /// [`Self::from_env`].
    pub fn choose(dir: Option<&Path>, no_cache: bool) -> Self {
        if no_cache {
            SetupCache::Off
        } else if let Some(d) = dir {
            SetupCache::Dir(d.to_path_buf())
        } else {
            Self::from_env()
        }
    }

    /// `REGOLITH_CACHE` (`off`, `none`, `0` or `false`: no cache; empty or unset: the default
    /// folder), else [`Self::default_dir`].
    pub fn from_env() -> Self {
        Self::from_vars(|k| std::env::var_os(k).map(|v| v.to_string_lossy().into_owned()))
    }

    /// [`Self::from_env`] over any environment (tests).
    pub fn from_vars(var: impl Fn(&str) -> Option<String>) -> Self {
        match var(CACHE_VAR).as_deref().map(str::trim) {
            Some(v) if ["off", "none", "0", "false"].contains(&v.to_ascii_lowercase().as_str()) => SetupCache::Off,
            Some(v) if !v.is_empty() => SetupCache::Dir(PathBuf::from(v)),
            _ => Self::default_dir(var).map_or(SetupCache::Off, SetupCache::Dir),
        }
    }

    /// `$XDG_CACHE_HOME/regolith` (when absolute, as the XDG base directory spec asks), else
    /// `$HOME/.cache/regolith`; None without either.
    pub fn default_dir(var: impl Fn(&str) -> Option<String>) -> Option<PathBuf> {
        let xdg = var("XDG_CACHE_HOME").map(PathBuf::from).filter(|p| p.is_absolute());
        let home = || var("HOME").filter(|h| !h.is_empty()).map(|h| PathBuf::from(h).join(".cache"));
        xdg.or_else(home).map(|d| d.join("regolith"))
    }

    pub fn is_on(&self) -> bool {
        matches!(self, SetupCache::Dir(_))
    }

    /// The entry's path under the cache folder.
    pub fn entry_path(&self, kind: EntryKind, key: &[u8; 32]) -> Option<PathBuf> {
        match self {
            SetupCache::Off => None,
            SetupCache::Dir(d) => {
                Some(d.join(format!("v{FORMAT_VERSION}")).join(kind.name()).join(format!("{}.bin", hex(key))))
            }
        }
    }

    /// The value under `key`: read and decoded when a verified entry holds it, else built and
    /// stored. `decode` refuses (None) a payload that does not fit; a failure to store is
    /// reported on stderr and never fails the run.
    pub fn get_or_build<T>(
        &self,
        kind: EntryKind,
        key: &[u8; 32],
        decode: impl FnOnce(&[u8]) -> Option<T>,
        build: impl FnOnce() -> T,
        encode: impl FnOnce(&T) -> Vec<u8>,
    ) -> (T, CacheUse) {
        match self.get_or_try_build(kind, key, decode, || Ok::<T, std::convert::Infallible>(build()), encode) {
            Ok(v) => v,
            Err(never) => match never {},
        }
    }

    /// [`Self::get_or_build`] for a build that may fail: its error is returned and nothing is
    /// stored.
    pub fn get_or_try_build<T, E>(
        &self,
        kind: EntryKind,
        key: &[u8; 32],
        decode: impl FnOnce(&[u8]) -> Option<T>,
        build: impl FnOnce() -> Result<T, E>,
        encode: impl FnOnce(&T) -> Vec<u8>,
    ) -> Result<(T, CacheUse), E> {
        let Some(path) = self.entry_path(kind, key) else { return Ok((build()?, CacheUse::Built)) };
        let problem = match std::fs::read(&path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => Some(format!("unreadable: {e}")),
            Ok(bytes) => match decode_entry(&bytes, kind, key).map(decode) {
                Ok(Some(value)) => {
                    // Recently used: the size bound removes the oldest first.
                    let _ = std::fs::File::options()
                        .append(true)
                        .open(&path)
                        .and_then(|f| f.set_modified(SystemTime::now()));
                    return Ok((value, CacheUse::Hit(path)));
                }
                Ok(None) => Some("not of this build's shape".to_string()),
                Err(why) => Some(why),
            },
        };
        if let Some(why) = &problem {
            eprintln!("regolith: warning: set-up cache entry {} is {why}; rebuilding it", path.display());
        }
        let value = build()?;
        if let Err(e) = frame_writer::write_atomic(&path, &encode_entry(kind, key, &encode(&value))) {
            eprintln!("regolith: warning: cannot store the set-up cache entry {}: {e}", path.display());
        } else if let SetupCache::Dir(d) = self {
            prune(d, max_bytes());
        }
        let used = match problem {
            None => CacheUse::Stored(path),
            Some(why) => CacheUse::Replaced(path, why),
        };
        Ok((value, used))
    }
}

/// The size bound from [`MAX_BYTES_VAR`], else [`DEFAULT_MAX_BYTES`].
fn max_bytes() -> u64 {
    std::env::var(MAX_BYTES_VAR)
        .ok()
        .and_then(|v| v.trim().parse::<u64>().ok())
        .map_or(DEFAULT_MAX_BYTES, |mb| mb << 20)
}

/// The program as the cache knows it: its version and the fingerprint of the source and locked
/// dependencies it was built from (build.rs), so a rebuilt program with changed code never
/// reads what another build stored.
pub const PROGRAM: &str = concat!(env!("CARGO_PKG_VERSION"), "+", env!("REGOLITH_SOURCE_DIGEST"));

/// The key of a build: its kind, the program's version, the entry format, and the caller's
/// inputs (`inputs` adds them to the hash).
pub fn key(kind: EntryKind, inputs: impl FnOnce(ContentHash) -> ContentHash) -> [u8; 32] {
    key_for_version(PROGRAM, kind, inputs)
}

fn key_for_version(version: &str, kind: EntryKind, inputs: impl FnOnce(ContentHash) -> ContentHash) -> [u8; 32] {
    let h = ContentHash::new().str("regolith set-up cache").str(version).u64(FORMAT_VERSION as u64).str(kind.name());
    inputs(h).finish()
}

/// An entry: `RGLCACHE`, format version (u32), kind (u32), key (32 bytes), payload length
/// (u64), the payload, then the SHA-256 of everything before it.
pub fn encode_entry(kind: EntryKind, key: &[u8; 32], payload: &[u8]) -> Vec<u8> {
    let mut b = Vec::with_capacity(HEADER_BYTES + payload.len() + 32);
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    b.extend_from_slice(&kind.tag().to_le_bytes());
    b.extend_from_slice(key);
    b.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    b.extend_from_slice(payload);
    let sum = sha256(&b);
    b.extend_from_slice(&sum);
    b
}

/// The payload of an entry, after every check; Err says what is wrong.
pub fn decode_entry<'a>(b: &'a [u8], kind: EntryKind, key: &[u8; 32]) -> Result<&'a [u8], String> {
    if b.len() < HEADER_BYTES + 32 {
        return Err(format!("truncated ({} bytes)", b.len()));
    }
    let (body, sum) = b.split_at(b.len() - 32);
    if sha256(body) != sum {
        return Err("corrupt (checksum mismatch)".into());
    }
    let u32_at = |i: usize| u32::from_le_bytes(body[i..i + 4].try_into().expect("4 bytes"));
    let len = u64::from_le_bytes(body[48..56].try_into().expect("8 bytes"));
    if &body[..8] != MAGIC || u32_at(8) != FORMAT_VERSION || u32_at(12) != kind.tag() {
        return Err("not an entry of this format".into());
    }
    if &body[16..48] != key {
        return Err("an entry of another key".into());
    }
    if len != (body.len() - HEADER_BYTES) as u64 {
        return Err("truncated (payload length)".into());
    }
    Ok(&body[HEADER_BYTES..])
}

/// Removes the least recently used entries (and forgotten partial files over an hour old) until
/// the folder holds at most `max` bytes. Other processes may prune at the same time: an entry
/// removed under a reader is only a miss for the next one.
fn prune(dir: &Path, max: u64) {
    let mut files = Vec::new();
    let mut stack = vec![dir.join(format!("v{FORMAT_VERSION}"))];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        for e in entries.flatten() {
            let (path, Ok(meta)) = (e.path(), e.metadata()) else { continue };
            if meta.is_dir() {
                stack.push(path);
            } else {
                let when = meta.modified().unwrap_or(SystemTime::UNIX_EPOCH);
                let partial = path.extension().is_none_or(|x| x != "bin");
                let stale = when.elapsed().is_ok_and(|a| a.as_secs() > 3600);
                if partial && stale {
                    let _ = std::fs::remove_file(&path);
                } else if !partial {
                    files.push((when, meta.len(), path));
                }
            }
        }
    }
    let mut total: u64 = files.iter().map(|f| f.1).sum();
    files.sort();
    for (_, len, path) in files {
        if total <= max {
            break;
        }
        if std::fs::remove_file(&path).is_ok() {
            total -= len;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vars<'a>(pairs: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| pairs.iter().find(|(n, _)| *n == k).map(|(_, v)| v.to_string())
    }

    #[test]
    fn the_folder_comes_from_the_flag_the_variable_or_the_xdg_default() {
        let home = [("HOME", "/home/u")];
        assert_eq!(SetupCache::from_vars(vars(&home)), SetupCache::Dir("/home/u/.cache/regolith".into()));
        let xdg = [("HOME", "/home/u"), ("XDG_CACHE_HOME", "/var/c")];
        assert_eq!(SetupCache::from_vars(vars(&xdg)), SetupCache::Dir("/var/c/regolith".into()));
        // A relative XDG_CACHE_HOME is ignored, as the spec says.
        let rel = [("HOME", "/home/u"), ("XDG_CACHE_HOME", "rel")];
        assert_eq!(SetupCache::from_vars(vars(&rel)), SetupCache::Dir("/home/u/.cache/regolith".into()));
        let set = [("HOME", "/home/u"), (CACHE_VAR, "/scratch/c")];
        assert_eq!(SetupCache::from_vars(vars(&set)), SetupCache::Dir("/scratch/c".into()));
        for off in ["off", "OFF", "none", "0", "false"] {
            assert_eq!(SetupCache::from_vars(vars(&[("HOME", "/h"), (CACHE_VAR, off)])), SetupCache::Off);
        }
        assert_eq!(SetupCache::from_vars(vars(&[])), SetupCache::Off);
        assert_eq!(SetupCache::choose(Some(Path::new("/x")), true), SetupCache::Off);
        assert_eq!(SetupCache::choose(Some(Path::new("/x")), false), SetupCache::Dir("/x".into()));
    }

    #[test]
    fn an_entry_reads_back_and_any_damage_is_refused() {
        let k = key(EntryKind::Horizons, |h| h.u64(7));
        let e = encode_entry(EntryKind::Horizons, &k, b"payload");
        assert_eq!(decode_entry(&e, EntryKind::Horizons, &k).unwrap(), b"payload");
        for i in 0..e.len() {
            let mut bad = e.clone();
            bad[i] ^= 0x10;
            assert!(decode_entry(&bad, EntryKind::Horizons, &k).is_err(), "flipped byte {i}");
        }
        for n in 0..e.len() {
            assert!(decode_entry(&e[..n], EntryKind::Horizons, &k).is_err(), "truncated to {n}");
        }
        let other = key(EntryKind::Horizons, |h| h.u64(8));
        assert!(decode_entry(&e, EntryKind::Horizons, &other).is_err());
    }

    #[test]
    fn keys_change_with_the_inputs_and_the_program_version() {
        let k = |v: &str, x: u64| key_for_version(v, EntryKind::Horizons, |h| h.u64(x));
        assert_eq!(k("0.1.0", 1), k("0.1.0", 1));
        assert_ne!(k("0.1.0", 1), k("0.1.1", 1));
        assert_ne!(k("0.1.0", 1), k("0.1.0", 2));
    }

    #[test]
    fn a_corrupt_entry_is_rebuilt_and_replaced() {
        let dir = std::env::temp_dir().join(format!("regolith-setup-cache-unit-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let cache = SetupCache::Dir(dir.clone());
        let k = key(EntryKind::Horizons, |h| h.u64(1));
        let get = |built: &std::cell::Cell<u32>| {
            cache.get_or_build(
                EntryKind::Horizons,
                &k,
                |b| Some(b.to_vec()),
                || {
                    built.set(built.get() + 1);
                    b"abc".to_vec()
                },
                |v| v.clone(),
            )
        };
        let built = std::cell::Cell::new(0);
        let (v, used) = get(&built);
        assert!(matches!(used, CacheUse::Stored(_)) && v == b"abc" && built.get() == 1);
        let (v, used) = get(&built);
        assert!(matches!(used, CacheUse::Hit(_)) && v == b"abc" && built.get() == 1);
        let path = cache.entry_path(EntryKind::Horizons, &k).unwrap();
        let mut bytes = std::fs::read(&path).unwrap();
        bytes[HEADER_BYTES] ^= 1;
        std::fs::write(&path, &bytes).unwrap();
        let (v, used) = get(&built);
        assert!(matches!(used, CacheUse::Replaced(..)) && v == b"abc" && built.get() == 2, "{used:?}");
        assert!(matches!(get(&built).1, CacheUse::Hit(_)));
        // The size bound drops the oldest entries first.
        prune(&dir, 0);
        assert!(!path.exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
