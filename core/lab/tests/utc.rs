use coflyers_lab::utc::{UtcTime, civil_from_days};

#[test]
fn known_days() {
    assert_eq!(civil_from_days(0), (1970, 1, 1));
    assert_eq!(civil_from_days(-1), (1969, 12, 31));
    assert_eq!(civil_from_days(19_782), (2024, 2, 29));
    assert_eq!(civil_from_days(47_541), (2100, 3, 1));
    assert_eq!(civil_from_days(-135_081), (1600, 2, 29));
}

/// Naive day-by-day calendar walk agrees with the closed form over 1800..2300.
#[test]
fn matches_naive_calendar() {
    let leap = |y: i64| (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
    let month_len = |y: i64, m: u32| match m {
        2 if leap(y) => 29,
        2 => 28,
        4 | 6 | 9 | 11 => 30,
        _ => 31,
    };
    // 1800-01-01 is day -62_091.
    let (mut y, mut m, mut d) = (1800i64, 1u32, 1u32);
    for days in -62_091i64..120_000 {
        assert_eq!(civil_from_days(days), (y, m, d), "day {days}");
        d += 1;
        if d > month_len(y, m) {
            d = 1;
            m += 1;
            if m > 12 {
                m = 1;
                y += 1;
            }
        }
    }
    assert_eq!((y, m, d), (2298, 7, 20));
}

#[test]
fn unix_seconds_to_time_of_day() {
    let t = UtcTime::from_unix_secs(1_709_251_199);
    assert_eq!(
        t,
        UtcTime {
            year: 2024,
            month: 2,
            day: 29,
            hour: 23,
            minute: 59,
            second: 59
        }
    );
    assert_eq!(t.compact(), "20240229-235959");
    assert_eq!(
        UtcTime::from_unix_secs(1_709_251_200).compact(),
        "20240301-000000"
    );
    assert_eq!(UtcTime::from_unix_secs(-1).compact(), "19691231-235959");
    assert_eq!(UtcTime::from_unix_secs(0).compact(), "19700101-000000");
}

#[test]
fn now_is_after_2024() {
    let now = UtcTime::now();
    assert!(now.year >= 2024, "{now:?}");
    assert!((1..=12).contains(&now.month) && (1..=31).contains(&now.day));
    assert!(now.hour < 24 && now.minute < 60 && now.second < 60);
}
