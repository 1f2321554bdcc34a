//! The one formatting of timestamps: nanoseconds since the Unix epoch (UTC, proleptic
//! Gregorian calendar, no leap seconds, as `CLOCK_REALTIME` and MCAP log times count them).

/// Days since 1970-01-01 to (year, month 1..=12, day 1..=31) (H. Hinnant's `civil_from_days`).
pub fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

/// The calendar fields of `ns`: (year, month, day, hour, minute, second, millisecond).
fn fields(ns: u64) -> (i64, u32, u32, u64, u64, u64, u64) {
    let secs = ns / 1_000_000_000;
    let ms = (ns % 1_000_000_000) / 1_000_000;
    let (y, m, d) = civil_from_days((secs / 86_400) as i64);
    let rem = secs % 86_400;
    (y, m, d, rem / 3600, rem / 60 % 60, rem % 60, ms)
}

/// `YYYY-MM-DDTHH:MM:SS.mmmZ` (ISO 8601, milliseconds truncated), as `slew info` prints.
pub fn utc(ns: u64) -> String {
    let (y, m, d, h, min, s, ms) = fields(ns);
    format!("{y:04}-{m:02}-{d:02}T{h:02}:{min:02}:{s:02}.{ms:03}Z")
}

/// `YYYYMMDD-HHMMSS` (seconds truncated), for file names such as `demo-<stamp>.mcap`.
pub fn file_stamp(ns: u64) -> String {
    let (y, m, d, h, min, s, _) = fields(ns);
    format!("{y:04}{m:02}{d:02}-{h:02}{min:02}{s:02}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(20_454), (2026, 1, 1));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
        assert_eq!(civil_from_days(-1), (1969, 12, 31));
    }

    #[test]
    fn formats() {
        assert_eq!(utc(0), "1970-01-01T00:00:00.000Z");
        assert_eq!(utc(1_765_715_267_123_000_000), "2025-12-14T12:27:47.123Z");
        assert_eq!(utc(951_782_400_000_000_000), "2000-02-29T00:00:00.000Z");
        assert_eq!(file_stamp(1_765_715_267_999_000_000), "20251214-122747");
        assert_eq!(file_stamp(0), "19700101-000000");
    }
}
