//! Nelder–Mead simplex search with the dimension-adaptive coefficients of Gao & Han (2012): derivative-free, so
//! the objective may be piecewise constant at the pixel scale, as silhouette overlaps are.

/// Settings of one search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchSettings {
    /// Edge length of the initial simplex along every coordinate.
    pub initial_step: f64,
    /// Stop when every vertex is within this distance (per coordinate) of the best one.
    pub tolerance: f64,
    /// Stop after this many evaluations.
    pub max_evaluations: usize,
}

/// The best point found, its value and the evaluations used.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchResult {
    /// The best point.
    pub x: Vec<f64>,
    /// Its value.
    pub value: f64,
    /// Evaluations of the objective.
    pub evaluations: usize,
}

/// Minimises `f` from `x0`. `f` may return `f64::INFINITY` for points outside the feasible set (the search then
/// shrinks towards the best vertex); evaluations are in a fixed order, so the search is deterministic.
pub fn nelder_mead(
    mut f: impl FnMut(&[f64]) -> f64,
    x0: &[f64],
    settings: SearchSettings,
) -> SearchResult {
    let n = x0.len();
    let nf = n as f64;
    let (alpha, beta, gamma, delta) = if n >= 2 {
        (1.0, 1.0 + 2.0 / nf, 0.75 - 1.0 / (2.0 * nf), 1.0 - 1.0 / nf)
    } else {
        (1.0, 2.0, 0.5, 0.5)
    };
    let mut evals = 0usize;
    let mut eval = |x: &[f64], evals: &mut usize| {
        *evals += 1;
        let v = f(x);
        if v.is_nan() {
            f64::INFINITY
        } else {
            v
        }
    };
    let mut simplex: Vec<(Vec<f64>, f64)> = Vec::with_capacity(n + 1);
    let v0 = eval(x0, &mut evals);
    simplex.push((x0.to_vec(), v0));
    for i in 0..n {
        let mut x = x0.to_vec();
        x[i] += settings.initial_step;
        let v = eval(&x, &mut evals);
        simplex.push((x, v));
    }
    let order = |s: &mut Vec<(Vec<f64>, f64)>| s.sort_by(|a, b| a.1.total_cmp(&b.1));
    order(&mut simplex);
    while evals < settings.max_evaluations {
        let spread = simplex[1..]
            .iter()
            .flat_map(|(x, _)| x.iter().zip(&simplex[0].0).map(|(a, b)| (a - b).abs()))
            .fold(0.0, f64::max);
        if spread <= settings.tolerance {
            break;
        }
        let mut centroid = vec![0.0; n];
        for (x, _) in &simplex[..n] {
            for (c, v) in centroid.iter_mut().zip(x) {
                *c += v / nf;
            }
        }
        let worst = simplex[n].clone();
        let towards = |t: f64| -> Vec<f64> {
            centroid
                .iter()
                .zip(&worst.0)
                .map(|(c, w)| c + t * (c - w))
                .collect()
        };
        let xr = towards(alpha);
        let fr = eval(&xr, &mut evals);
        if fr < simplex[0].1 {
            let xe = towards(alpha * beta);
            let fe = eval(&xe, &mut evals);
            simplex[n] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < simplex[n - 1].1 {
            simplex[n] = (xr, fr);
        } else {
            let (xc, fc) = if fr < worst.1 {
                let xc = towards(alpha * gamma);
                let fc = eval(&xc, &mut evals);
                (xc, fc)
            } else {
                let xc = towards(-gamma);
                let fc = eval(&xc, &mut evals);
                (xc, fc)
            };
            if fc < worst.1.min(fr) {
                simplex[n] = (xc, fc);
            } else {
                let best = simplex[0].0.clone();
                for vertex in simplex.iter_mut().skip(1) {
                    let x: Vec<f64> = best
                        .iter()
                        .zip(&vertex.0)
                        .map(|(b, v)| b + delta * (v - b))
                        .collect();
                    let v = eval(&x, &mut evals);
                    *vertex = (x, v);
                }
            }
        }
        order(&mut simplex);
    }
    let (x, value) = simplex.swap_remove(0);
    SearchResult {
        x,
        value,
        evaluations: evals,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_minimum_of_a_rotated_quadratic() {
        // f = Σ (x_i − i)² + 0.5 (x_0 − x_1)² in 6-D: minimum at the solution of the normal equations, by hand:
        // ∂/∂x0: 2(x0 − 0) + (x0 − x1) = 0, ∂/∂x1: 2(x1 − 1) − (x0 − x1) = 0 → x0 = 0.25, x1 = 0.75; others x_i = i.
        let f = |x: &[f64]| {
            x.iter()
                .enumerate()
                .map(|(i, v)| (v - i as f64).powi(2))
                .sum::<f64>()
                + 0.5 * (x[0] - x[1]).powi(2)
        };
        let r = nelder_mead(
            f,
            &[3.0; 6],
            SearchSettings {
                initial_step: 1.0,
                tolerance: 1e-7,
                max_evaluations: 20_000,
            },
        );
        let want = [0.25, 0.75, 2.0, 3.0, 4.0, 5.0];
        for (a, b) in r.x.iter().zip(want) {
            assert!((a - b).abs() < 1e-5, "{:?}", r.x);
        }
        assert!(r.evaluations < 20_000);
    }

    #[test]
    fn infeasible_points_are_avoided_and_the_search_is_deterministic() {
        // Minimum of (x − 2)² on x ≤ 1 (infinite outside) is the boundary x = 1.
        let f = |x: &[f64]| {
            if x[0] > 1.0 {
                f64::INFINITY
            } else {
                (x[0] - 2.0).powi(2) + x[1] * x[1]
            }
        };
        let s = SearchSettings {
            initial_step: 0.5,
            tolerance: 1e-9,
            max_evaluations: 5_000,
        };
        let a = nelder_mead(f, &[0.0, 0.3], s);
        let b = nelder_mead(f, &[0.0, 0.3], s);
        assert_eq!(a, b);
        assert!(
            (a.x[0] - 1.0).abs() < 1e-4 && a.x[1].abs() < 1e-4,
            "{:?}",
            a.x
        );
    }
}
