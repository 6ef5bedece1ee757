//! Where and from what a report came: the commit the program was built from, the machine, the date, the
//! command line. Nothing is shelled out: the commit is read from the checkout's git files when the crate is
//! built (`build.rs`), the date from the system clock.

use serde::Serialize;

/// The commit the crate was built from (`build.rs`), "unknown" outside a git checkout.
pub const BUILD_COMMIT: &str = env!("KINSEG_GIT_COMMIT");

/// Provenance of a run, as written in `report.json` (`provenance`) and in `report.md` ("## Run").
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Provenance {
    /// Commit of the build (`None` when built outside a git checkout).
    pub commit: Option<String>,
    /// Whether the build's work tree had uncommitted changes (`None`: not recorded).
    pub worktree_modified: Option<bool>,
    /// The crate's version.
    pub kinseg_version: String,
    /// CPU model name (`/proc/cpuinfo`).
    pub cpu: Option<String>,
    /// Available parallelism.
    pub cores: Option<usize>,
    /// Total memory, GiB with one decimal (`/proc/meminfo`).
    pub memory_gib: Option<f64>,
    /// Operating system (`std::env::consts::OS`).
    pub os: String,
    /// Architecture (`std::env::consts::ARCH`).
    pub arch: String,
    /// The widest vector unit of the CPU that the matrix products use (`avx512f`, `avx2` or `sse2` on x86-64;
    /// `None` elsewhere). The `gemm` crate picks its kernels and blocking by it at run time, so trained weights
    /// and scores are the same to the bit only between machines with the same one.
    pub vector_unit: Option<String>,
    /// Date and time of the report, UTC, RFC 3339 to the second (`2026-12-24T00:00:00Z`).
    pub date_utc: Option<String>,
    /// The command line, arguments joined by spaces.
    pub command: String,
}

impl Provenance {
    /// The provenance of this process now: build commit, this machine, the clock, `std::env::args`.
    pub fn of_this_process() -> Self {
        let cpu = std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        });
        let memory_gib = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("MemTotal:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
                .map(|kb| (kb / 1024.0 / 1024.0 * 10.0).round() / 10.0)
        });
        let date_utc = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .ok()
            .map(|d| rfc3339_utc(d.as_secs()));
        Self {
            commit: (BUILD_COMMIT != "unknown").then(|| BUILD_COMMIT.to_string()),
            worktree_modified: None,
            kinseg_version: env!("CARGO_PKG_VERSION").to_string(),
            cpu,
            cores: std::thread::available_parallelism().map(|n| n.get()).ok(),
            memory_gib,
            os: std::env::consts::OS.to_string(),
            arch: std::env::consts::ARCH.to_string(),
            vector_unit: kinseg_model::ops::vector_unit().map(str::to_string),
            date_utc,
            command: std::env::args().collect::<Vec<_>>().join(" "),
        }
    }
}

/// The civil date (year, month 1–12, day 1–31) of `days` since 1970-01-01 in the proleptic Gregorian
/// calendar (H. Hinnant's `civil_from_days`).
pub fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097); // [0, 146096]
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365; // [0, 399]
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100); // [0, 365]
    let mp = (5 * doy + 2) / 153; // [0, 11], March first
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    // Both are in range by construction: day in [1, 31], month in [1, 12].
    (year, month as u32, day as u32)
}

/// `secs` since the Unix epoch as UTC in RFC 3339 to the second: `YYYY-MM-DDTHH:MM:SSZ`.
pub fn rfc3339_utc(secs: u64) -> String {
    let days = secs / 86_400;
    let rem = secs % 86_400;
    // u64 seconds / 86400 is below 2^47: it fits an i64.
    let (y, m, d) = civil_from_days(days as i64);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Expected values from GNU date: `date -u -d @N +%Y-%m-%dT%H:%M:%SZ`.
    #[test]
    fn rfc3339_matches_gnu_date() {
        for (secs, text) in [
            (0, "1970-01-01T00:00:00Z"),
            (951_782_400, "2000-02-29T00:00:00Z"),
            (1_798_070_400, "2026-12-24T00:00:00Z"),
            (1_709_251_199, "2024-02-29T23:59:59Z"),
            (4_107_542_399, "2100-02-28T23:59:59Z"),
            (4_107_542_400, "2100-03-01T00:00:00Z"),
            (253_402_300_799, "9999-12-31T23:59:59Z"),
        ] {
            assert_eq!(rfc3339_utc(secs), text, "{secs}");
        }
    }

    #[test]
    fn civil_from_days_before_the_epoch() {
        // GNU date: `date -u -d @-86400` is 1969-12-31, `date -u -d @-62162035200` (-719468 days) 0000-03-01.
        assert_eq!(civil_from_days(-1), (1969, 12, 31));
        assert_eq!(civil_from_days(-719_468), (0, 3, 1));
    }

    #[test]
    fn the_json_keys_are_the_reports() {
        let p = Provenance::of_this_process();
        let v = serde_json::to_value(&p).expect("serialisable");
        let keys: Vec<&str> = v
            .as_object()
            .expect("an object")
            .keys()
            .map(String::as_str)
            .collect();
        let mut want = vec![
            "arch",
            "command",
            "commit",
            "cores",
            "cpu",
            "date_utc",
            "kinseg_version",
            "memory_gib",
            "os",
            "vector_unit",
            "worktree_modified",
        ];
        let mut got = keys.clone();
        got.sort_unstable();
        want.sort_unstable();
        assert_eq!(got, want);
        assert!(p
            .date_utc
            .is_some_and(|d| d.len() == 20 && d.ends_with('Z')));
        assert_eq!(p.kinseg_version, env!("CARGO_PKG_VERSION"));
    }
}
