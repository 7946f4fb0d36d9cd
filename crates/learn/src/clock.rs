//! The civil date and time (UTC) of the system clock, for what is named or stamped by when it
//! was made (a training's default folder, an experiment's products).

/// A moment to the second, UTC.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UtcTime {
    pub year: i64,
    pub month: u32,
    pub day: u32,
    pub hour: u32,
    pub minute: u32,
    pub second: u32,
}

impl UtcTime {
    /// Now, by the system clock (1970-01-01 if it stands before).
    pub fn now() -> UtcTime {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        UtcTime::from_unix_s(secs)
    }

    /// The moment `secs` seconds after 1970-01-01 00:00 UTC.
    pub fn from_unix_s(secs: u64) -> UtcTime {
        let (days, rest) = ((secs / 86_400) as i64, secs % 86_400);
        // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
        let z = days + 719_468;
        let era = z.div_euclid(146_097);
        let doe = z - era * 146_097;
        let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
        let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
        let mp = (5 * doy + 2) / 153;
        let day = doy - (153 * mp + 2) / 5 + 1;
        let month = if mp < 10 { mp + 3 } else { mp - 9 };
        UtcTime {
            year: yoe + era * 400 + i64::from(month <= 2),
            month: month as u32,
            day: day as u32,
            hour: (rest / 3600) as u32,
            minute: (rest % 3600 / 60) as u32,
            second: (rest % 60) as u32,
        }
    }

    /// `YYYY-MM-DD`.
    pub fn date(&self) -> String {
        format!("{:04}-{:02}-{:02}", self.year, self.month, self.day)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unix_seconds_become_the_civil_date_and_time() {
        let t = |year, month, day, hour, minute, second| UtcTime {
            year,
            month,
            day,
            hour,
            minute,
            second,
        };
        assert_eq!(UtcTime::from_unix_s(0), t(1970, 1, 1, 0, 0, 0));
        assert_eq!(
            UtcTime::from_unix_s(1_700_000_000),
            t(2023, 11, 14, 22, 13, 20)
        );
        // A leap day, and the last second of a century year that is one.
        assert_eq!(UtcTime::from_unix_s(951_782_400), t(2000, 2, 29, 0, 0, 0));
        assert_eq!(
            UtcTime::from_unix_s(978_307_199),
            t(2000, 12, 31, 23, 59, 59)
        );
        assert_eq!(UtcTime::from_unix_s(951_782_400).date(), "2000-02-29");
    }
}
