//! Statistics for the sampling tests: the chi-square goodness-of-fit p-value (pbrt's and
//! Mitsuba's test of a sampling routine against its density).

/// The p-value of observed counts against expected ones, cells with an expected count under 5
/// pooled (in order of expectation), as pbrt does. Panics if a count falls where nothing is
/// expected: a sample where the density is zero.
pub(crate) fn chi2_p_value(observed: &[f64], expected: &[f64]) -> f64 {
    let (hist, expected) = (observed, expected);
    // Pool the cells with small expectations, in order of expectation.
    let mut cells: Vec<(f64, f64)> = expected.iter().copied().zip(hist.iter().copied()).collect();
    cells.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut chi2, mut dof, mut pool_e, mut pool_o) = (0.0f64, 0i64, 0.0f64, 0.0f64);
    for (e, o) in cells {
        if e == 0.0 {
            assert!(o == 0.0, "a sample fell where the pdf is zero");
            continue;
        }
        if e < 5.0 {
            pool_e += e;
            pool_o += o;
            if pool_e >= 5.0 {
                chi2 += (pool_o - pool_e).powi(2) / pool_e;
                dof += 1;
                (pool_e, pool_o) = (0.0, 0.0);
            }
            continue;
        }
        chi2 += (o - e).powi(2) / e;
        dof += 1;
    }
    if pool_e > 0.0 {
        chi2 += (pool_o - pool_e).powi(2) / pool_e;
        dof += 1;
    }
    gamma_q((dof - 1).max(1) as f64 / 2.0, chi2 / 2.0)
}

/// The regularised upper incomplete gamma Q(a, x) (Numerical Recipes' series / continued
/// fraction), for the chi-square p-value.
fn gamma_q(a: f64, x: f64) -> f64 {
    fn ln_gamma(x: f64) -> f64 {
        let c = [
            76.18009172947146,
            -86.50532032941677,
            24.01409824083091,
            -1.231739572450155,
            0.1208650973866179e-2,
            -0.5395239384953e-5,
        ];
        let mut y = x;
        let t = x + 5.5 - (x + 0.5) * (x + 5.5).ln();
        let mut s = 1.000000000190015;
        for ci in c {
            y += 1.0;
            s += ci / y;
        }
        -t + (2.5066282746310005 * s / x).ln()
    }
    if x < a + 1.0 {
        let (mut sum, mut del, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..10_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-14 {
                break;
            }
        }
        1.0 - sum * (-x + a * x.ln() - ln_gamma(a)).exp()
    } else {
        let (mut b, mut c, mut d) = (x + 1.0 - a, 1e300, 1.0 / (x + 1.0 - a));
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            d = if d.abs() < 1e-300 { 1e-300 } else { d };
            c = b + an / c;
            c = if c.abs() < 1e-300 { 1e-300 } else { c };
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-14 {
                break;
            }
        }
        (-x + a * x.ln() - ln_gamma(a)).exp() * h
    }
}
