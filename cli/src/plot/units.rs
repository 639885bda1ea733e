//! How a recorded unit is shown on an axis: angles in degrees when asked
//! (`--deg`), every other unit as recorded (SI), and the quantity a unit
//! measures for the axis's caption.
//!
//! A unit is a product of factors `BASE` or `BASE^N`, joined by `*` and
//! `/` (each `/` divides by the one factor after it): `rad/s^2`, `N*m`.
//! Converting to degrees scales a value by (180/π)^e, e the exponent of
//! `rad` in the unit; a unit that is not such a product (`m and rad`) is
//! left as it is.

/// A unit as shown, and the factor that takes a recorded value to it.
#[derive(Clone, Debug, PartialEq)]
pub struct Shown {
    /// The unit on the axis: `deg/s`, `N*m`.
    pub unit: String,
    /// Shown value = recorded value × factor.
    pub factor: f64,
}

/// `unit` as shown: with `degrees`, every `rad` becomes `deg` and the
/// factor is (180/π)^e; otherwise the unit itself and factor 1.
pub fn shown(unit: &str, degrees: bool) -> Shown {
    let same = Shown {
        unit: unit.to_string(),
        factor: 1.0,
    };
    if !degrees {
        return same;
    }
    let Some(factors) = factors(unit) else {
        return same;
    };
    if !factors.iter().any(|f| f.base == "rad") {
        return same;
    }
    let exponent: i32 = factors
        .iter()
        .filter(|f| f.base == "rad")
        .map(|f| f.exponent)
        .sum();
    let mut text = String::new();
    for (i, f) in factors.iter().enumerate() {
        if i > 0 {
            text.push(if f.divides { '/' } else { '*' });
        }
        text.push_str(if f.base == "rad" { "deg" } else { f.base });
        if f.power != 1 {
            text.push_str(&format!("^{}", f.power));
        }
    }
    Shown {
        unit: text,
        factor: (180.0 / std::f64::consts::PI).powi(exponent),
    }
}

/// What a unit measures, for an axis caption; `None` for a unit without a
/// usual name.
pub fn quantity(unit: &str) -> Option<&'static str> {
    Some(match unit {
        "rad" | "deg" => "angle",
        "m" => "length",
        "N" => "force",
        "N*m" => "moment",
        "s" => "time",
        "m/s" => "velocity",
        "rad/s" | "deg/s" => "angular velocity",
        "m/s^2" => "acceleration",
        "rad/s^2" | "deg/s^2" => "angular acceleration",
        "1" => "value",
        _ => return None,
    })
}

struct Factor<'a> {
    base: &'a str,
    /// The power as written (`2` in `s^2`).
    power: i32,
    /// Whether it follows a `/`.
    divides: bool,
    /// The signed exponent it contributes: −power after a `/`.
    exponent: i32,
}

/// The factors of `unit`, or `None` if it is not a product of factors.
fn factors(unit: &str) -> Option<Vec<Factor<'_>>> {
    let mut out = Vec::new();
    let mut divides = false;
    let mut rest = unit;
    loop {
        let end = rest.find(['*', '/']).unwrap_or(rest.len());
        let (base, power) = match rest[..end].split_once('^') {
            Some((b, p)) => (b, p.parse::<i32>().ok()?),
            None => (&rest[..end], 1),
        };
        if base.is_empty() || !base.chars().all(|c| c.is_ascii_alphanumeric()) {
            return None;
        }
        out.push(Factor {
            base,
            power,
            divides,
            exponent: if divides { -power } else { power },
        });
        if end == rest.len() {
            return Some(out);
        }
        divides = rest.as_bytes()[end] == b'/';
        rest = &rest[end + 1..];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DEG: f64 = 57.295_779_513_082_32;

    #[test]
    fn radians_become_degrees_with_their_exponent() {
        let cases = [
            ("rad", "deg", DEG),
            ("rad/s", "deg/s", DEG),
            ("rad/s^2", "deg/s^2", DEG),
            ("N*m/rad", "N*m/deg", 1.0 / DEG),
            ("rad^2", "deg^2", DEG * DEG),
            ("N*m", "N*m", 1.0),
            ("m", "m", 1.0),
        ];
        for (unit, want, factor) in cases {
            let s = shown(unit, true);
            assert_eq!(s.unit, want, "{unit}");
            assert!(
                (s.factor - factor).abs() <= 1e-12 * factor,
                "{unit}: {}",
                s.factor
            );
        }
    }

    #[test]
    fn units_that_are_not_products_and_radians_not_asked_for_stay() {
        for unit in ["m and rad", "N or N*m", "", "rad/", "rad^x"] {
            assert_eq!(shown(unit, true).unit, unit);
            assert_eq!(shown(unit, true).factor, 1.0);
        }
        assert_eq!(shown("rad/s", false).unit, "rad/s");
        assert_eq!(shown("rad/s", false).factor, 1.0);
    }
}
