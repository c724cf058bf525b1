//! Tests of the spike filter against its definition (docs/design.md section 12): the
//! filter, its screen, the median by bracket, the trend cache and the selections, each
//! compared bit for bit with medians by sorting.

use super::*;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

/// A steep sine (a change of up to 5 noise sigmas per sample) with unit white noise and
/// three spikes: exactly the spikes are flagged, and each is replaced by a value within
/// the noise of the true signal.
#[test]
fn detrended_filter_flags_exactly_the_spikes_of_a_steep_noisy_signal() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let noise = Normal::new(0.0, 1.0).unwrap();
    let truth = |i: usize| {
        let x = i as f64 / 20.0;
        Vector3::new(100.0 * x.sin(), 60.0 * (0.7 * x).cos(), 0.5 * i as f64)
    };
    let mut series: Vec<Vector3<f64>> = (0..2000)
        .map(|i| truth(i) + Vector3::from_fn(|_, _| noise.sample(&mut rng)))
        .collect();
    let spikes = [
        (300, Vector3::new(25.0, 0.0, 0.0)),
        (900, Vector3::new(0.0, -12.0, 0.0)),
        (1500, Vector3::new(0.0, 0.0, 40.0)),
    ];
    for (i, d) in spikes {
        series[i] += d;
    }
    let k = HampelConfig::default().half_width;
    let th = HampelConfig::default().threshold;
    let mut flagged = Vec::new();
    for mid in k..series.len() - k {
        if let Some((v, _)) = hampel(
            &series[mid - k..=mid + k],
            k,
            th,
            &mut Scratch::default(),
            None,
        ) {
            flagged.push(mid);
            assert!(
                (v - truth(mid)).amax() < 4.0,
                "{mid}: {v} vs {}",
                truth(mid)
            );
        }
    }
    assert_eq!(flagged, vec![300, 900, 1500]);
}

/// The test by definition, medians by sorting: what `hampel` must return bit for bit
/// (its shortcut only skips the MAD of samples that cannot be flagged).
fn hampel_by_sorting(
    series: &[Vector3<f64>],
    mid: usize,
    threshold: f64,
) -> Option<(Vector3<f64>, f64)> {
    let sorted_median = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        }
    };
    let mut out = series[mid];
    let mut worst = 0.0f64;
    for k in 0..3 {
        let col: Vec<f64> = series.iter().map(|v| v[k]).collect();
        let mut group = Vec::new();
        let line = robust_trend(&col, mid, &mut group);
        let res: Vec<f64> = col.iter().enumerate().map(|(j, x)| x - line(j)).collect();
        let med = sorted_median(&res);
        let dev: Vec<f64> = res.iter().map(|e| (e - med).abs()).collect();
        let mad = 1.4826 * sorted_median(&dev);
        let d = (res[mid] - med).abs();
        let scale = col.iter().map(|x| x.abs()).fold(0.0, f64::max);
        let score = if mad > 1e-9 * scale {
            d / mad
        } else if d > 1e-6 * scale {
            f64::INFINITY
        } else {
            0.0
        };
        if score > threshold {
            out[k] = line(mid) + med;
            worst = worst.max(score);
        }
    }
    (worst > 0.0).then_some((out, worst.min(f64::MAX)))
}

/// On noisy windows of odd and even length, with spikes of every size around the
/// threshold, flat (zero-MAD) stretches and thresholds from 0.5 to 20, the filter
/// agrees with the definition exactly: same flags, replacements and scores.
#[test]
fn filter_equals_the_definition_on_random_windows() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let noise = Normal::new(0.0, 1.0).unwrap();
    let (mut flagged, mut passed) = (0, 0);
    let mut scratch = Scratch::default();
    for case in 0..4000 {
        let n = 4 + case % 31;
        let mid = case % n;
        let flat = case % 7 == 0;
        let mut series: Vec<Vector3<f64>> = (0..n)
            .map(|j| {
                let trend = Vector3::new(0.2 * j as f64, 3.0, -((j * j) as f64) * 0.01);
                if flat {
                    trend
                } else {
                    trend + Vector3::from_fn(|_, _| noise.sample(&mut rng))
                }
            })
            .collect();
        let spike = (case % 13) as f64 * 0.8 * noise.sample(&mut rng);
        series[mid][case % 3] += spike;
        let threshold = [0.5, 2.0, 3.0, 5.0, 8.0, 20.0][case % 6];
        let got = hampel(&series, mid, threshold, &mut scratch, None);
        let want = hampel_by_sorting(&series, mid, threshold);
        assert_eq!(
            got, want,
            "case {case}: n {n}, mid {mid}, threshold {threshold}"
        );
        if got.is_some() {
            flagged += 1
        } else {
            passed += 1
        }
    }
    // both outcomes are exercised in quantity
    assert!(
        flagged > 500 && passed > 500,
        "{flagged} flagged, {passed} passed"
    );
}

/// The screen without the median passes a typical sample of a normal window whose
/// bracket holds the median, and passes nothing it cannot prove: not a spike, not a
/// window whose median has left the bracket, not a window holding a NaN.
#[test]
fn the_median_screen_passes_only_what_it_can_prove() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let noise = Normal::new(0.0, 1.0).unwrap();
    let mut passed = 0;
    for _ in 0..200 {
        let mut res: Vec<f64> = (0..31).map(|_| noise.sample(&mut rng)).collect();
        let mut sorted = res.clone();
        let med = median(&mut sorted);
        let guess = MedianGuess {
            median: med,
            half_width: 0.3,
        };
        let r_mid = res[15];
        passed += usize::from(screen(&res, r_mid, guess, 8.0, 3.0).passes);
        assert!(!screen(&res, 20.0, guess, 8.0, 20.0).passes);
        let away = MedianGuess {
            median: med + 3.0,
            ..guess
        };
        assert!(!screen(&res, r_mid, away, 8.0, 3.0).passes);
        res[3] = f64::NAN;
        assert!(!screen(&res, r_mid, guess, 8.0, 3.0).passes);
    }
    assert!(passed > 150, "{passed} of 200 typical samples passed");
}

/// After a failed screen, the median selected on the median's side of the bracket is
/// the median bit for bit: brackets below, around and above it, odd and even counts,
/// ties, zeros of both signs and a NaN.
#[test]
fn median_by_bracket_equals_the_median() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let noise = Normal::<f64>::new(0.0, 1.0).unwrap();
    let mut buf = Vec::new();
    for case in 0..4000 {
        let n = 1 + case % 32;
        let mut res: Vec<f64> = (0..n)
            .map(|j| match (case / 32) % 4 {
                0 => noise.sample(&mut rng),
                1 => (2.0 * noise.sample(&mut rng)).round(),
                2 => [0.0, -0.0, 1.0][j % 3],
                _ => noise.sample(&mut rng) * 1e-3,
            })
            .collect();
        if case % 97 == 0 {
            res[case % n] = f64::NAN;
        }
        let guess = MedianGuess {
            median: 2.0 * noise.sample(&mut rng),
            half_width: 0.5 * noise.sample(&mut rng).abs(),
        };
        let counts = screen(&res, 0.0, guess, 8.0, 3.0);
        let mut want = res.clone();
        let want = median(&mut want);
        let got = median_by_bracket(&mut res, guess.bracket(), counts, &mut buf);
        assert_eq!(got.to_bits(), want.to_bits(), "case {case}: n {n}");
    }
}

/// With its cache (the sorted groups carried from window to window), the filter slid
/// along a long noisy series with spikes, a flat stretch and the replacements written
/// back as the conditioner does equals the definition at every window.
#[test]
fn cached_filter_equals_the_definition_along_a_series() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
    let noise = Normal::new(0.0, 1.0).unwrap();
    for (n, mid) in [(31, 15), (31, 3), (9, 4), (8, 4)] {
        let mut series: Vec<Vector3<f64>> = (0..3000)
            .map(|j| {
                let x = j as f64 * 0.01;
                let trend = Vector3::new(50.0 * x.sin(), 3.0, -x * x);
                if (1000..1100).contains(&j) {
                    trend
                } else {
                    trend + Vector3::from_fn(|_, _| noise.sample(&mut rng))
                }
            })
            .collect();
        for j in (17..3000).step_by(53) {
            series[j][j % 3] += 20.0 * noise.sample(&mut rng);
        }
        let mut cache: [TrendCache; 3] = Default::default();
        let mut scratch = Scratch::default();
        let mut flagged = 0;
        for start in 0..series.len() - n {
            let window = &mut series[start..start + n];
            let want = hampel_by_sorting(window, mid, 8.0);
            let got = hampel(window, mid, 8.0, &mut scratch, Some(&mut cache));
            assert_eq!(got, want, "n {n}, window at {start}");
            if let Some((v, _)) = got {
                window[mid] = v;
                flagged += 1;
            }
        }
        assert!(flagged > 20, "n {n}: {flagged} flagged");
    }
}

/// A raw-channel conditioner followed by a base-channel one gives, bit for bit, the
/// samples and the rejections of one conditioner of every channel, across a segment
/// boundary and with spikes on every channel.
#[test]
fn split_conditioners_equal_one() {
    use crate::telemetry::{BaseState, Wrench};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let noise = Normal::new(0.0, 1e-3).unwrap();
    let mut v3 = |x: f64, spike: bool| {
        Vector3::new(x.sin(), (2.0 * x).cos(), 0.3 * x)
            + Vector3::from_fn(|_, _| noise.sample(&mut rng))
            + if spike {
                Vector3::new(0.5, 0.0, 0.0)
            } else {
                Vector3::zeros()
            }
    };
    let samples: Vec<AlignedSample> = (0..400)
        .map(|i| {
            let t = i as f64 * 0.005;
            let spike = i % 97 == 13;
            let mut base = BaseState::at_rest();
            base.linear_velocity = v3(t, spike);
            base.angular_velocity = v3(2.0 * t, i % 89 == 40);
            base.orientation = UnitQuaternion::from_scaled_axis(v3(0.1 * t, spike) * 0.1);
            let w = Wrench {
                force: v3(3.0 * t, i % 61 == 7),
                torque: v3(t + 1.0, false),
            };
            let c = Wrench {
                force: v3(t, false),
                torque: v3(0.5 * t, i % 71 == 3),
            };
            AlignedSample {
                t,
                time_ns: (t * 1e9) as u64,
                segment: usize::from(i >= 250),
                base,
                joint_position: nalgebra::DVector::zeros(0),
                joint_velocity: nalgebra::DVector::zeros(0),
                wrist: w,
                contact: c,
                raw_wrist: vec![TimedWrench { t, wrench: w }],
                raw_contact: vec![TimedWrench { t, wrench: c }],
            }
        })
        .collect();
    let config = HampelConfig::default();
    let mut all = Conditioner::new(config);
    let (mut raw, mut base) = (
        Conditioner::for_channels(config, Channels::Raw),
        Conditioner::for_channels(config, Channels::Base),
    );
    let (mut one, mut two) = (Vec::new(), Vec::new());
    for s in samples {
        one.extend(all.push(s.clone()));
        for r in raw.push(s) {
            two.extend(base.push(r));
        }
    }
    one.extend(all.finish());
    for r in raw.finish() {
        two.extend(base.push(r));
    }
    two.extend(base.finish());
    assert_eq!(one, two);
    let key = |r: &Rejected| (r.time_ns, r.channel);
    let mut split: Vec<Rejected> = raw
        .rejected()
        .iter()
        .chain(base.rejected())
        .cloned()
        .collect();
    split.sort_by_key(key);
    let mut whole = all.rejected().to_vec();
    whole.sort_by_key(key);
    assert!(whole.len() >= 20, "{} rejections", whole.len());
    assert_eq!(whole, split);
}

/// Replacing a value of a sorted run gives the run that removing it and inserting the
/// new one gives, bit for bit: ties, zeros of both signs, NaNs, values absent from the
/// run (then only inserted), new values below, among and above the others.
#[test]
fn sorted_replace_equals_remove_then_insert() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
    let noise = Normal::<f64>::new(0.0, 1.0).unwrap();
    let mut pick = |case: usize| match case % 5 {
        0 => noise.sample(&mut rng),
        1 => (2.0 * noise.sample(&mut rng)).round(),
        2 => {
            [0.0, -0.0, 1.0, f64::NAN, -f64::NAN][(noise.sample(&mut rng).abs() * 3.0) as usize % 5]
        }
        3 => 1e3 * noise.sample(&mut rng),
        _ => (noise.sample(&mut rng) * 0.5).round() * 0.5,
    };
    for case in 0..5000 {
        let n = 1 + case % 12;
        let mut v: Vec<f64> = (0..n).map(|_| pick(case)).collect();
        v.sort_by(f64::total_cmp);
        let old = if case % 7 == 0 {
            pick(case + 1)
        } else {
            v[case % n]
        };
        let new = pick(case + 2);
        let mut want = v.clone();
        if let Some(k) = want.iter().position(|y| y.to_bits() == old.to_bits()) {
            want.remove(k);
        }
        sorted_insert(&mut want, new);
        sorted_replace(&mut v, old, new);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&v), bits(&want), "case {case}: old {old}, new {new}");
    }
}

/// The scale from the sorted groups equals the pass over the window, bit for bit, as
/// the window slides over noise, spikes, zeros of both signs and a NaN (then it declines).
#[test]
fn cached_scale_equals_the_largest_magnitude() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
    let noise = Normal::<f64>::new(0.0, 1.0).unwrap();
    let mut col: Vec<f64> = (0..600)
        .map(|j| match j % 50 {
            7 => 40.0 * noise.sample(&mut rng),
            9 => -0.0,
            _ => (j as f64 * 0.05).sin() + 0.1 * noise.sample(&mut rng),
        })
        .collect();
    col[300] = f64::NAN;
    for (n, mid) in [(31, 15), (8, 4), (9, 0)] {
        let mut cache = TrendCache::default();
        let mut declined = 0;
        for start in 0..col.len() - n {
            let w = &col[start..start + n];
            cache.nodes(w, mid).expect("nodes");
            match cache.scale(w) {
                Some(s) => assert_eq!(s.to_bits(), largest_magnitude(w).to_bits()),
                None => declined += 1,
            }
        }
        assert!(declined > 0 && declined <= n, "n {n}: {declined} declined");
    }
}

/// `n` values for the selection tests, by `case % 4`: normal noise, rounded noise (ties),
/// ascending, descending.
fn selection_input(rng: &mut rand_chacha::ChaCha8Rng, case: usize, n: usize) -> Vec<f64> {
    let noise = Normal::<f64>::new(0.0, 1.0).unwrap();
    (0..n)
        .map(|j| match case % 4 {
            0 => noise.sample(rng),
            1 => (2.0f64 * noise.sample(rng)).round(),
            2 => j as f64,
            _ => -(j as f64),
        })
        .collect()
}

/// The selection by rank agrees with a sort on random, repeated, sorted and reversed
/// inputs, for every rank.
#[test]
fn kth_smallest_by_rank_equals_sorting() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    for case in 0..2000 {
        let n = 1 + case % RANK_SELECT_MAX;
        let v = selection_input(&mut rng, case, n);
        let mut sorted = v.clone();
        sorted.sort_by(f64::total_cmp);
        for (k, want) in sorted.iter().enumerate() {
            assert_eq!(kth_smallest_by_rank(&v, k), *want, "case {case}, k {k}");
        }
    }
}

/// The quickselect agrees with a sort on random, repeated and sorted inputs.
#[test]
fn select_finite_equals_sorting() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for case in 0..3000 {
        let n = 1 + case % 40;
        let mut v = selection_input(&mut rng, case, n);
        let mut sorted = v.clone();
        sorted.sort_by(f64::total_cmp);
        let k = case % n;
        assert_eq!(select_finite(&mut v, k), sorted[k], "case {case}");
        assert!(v[..k].iter().all(|x| *x <= sorted[k]), "case {case}");
    }
}

/// The trend reproduces a monotone parabola exactly whichever sample is tested, and a spike on
/// the tested sample does not move it.
#[test]
fn robust_trend_follows_a_parabola_exactly() {
    let f = |j: usize| 3.0 + 2.5 * j as f64 - 0.03 * (j * j) as f64; // monotone on 0..31
    for mid in [0, 7, 15, 30] {
        let mut col: Vec<f64> = (0..31).map(f).collect();
        col[mid] += 1e3;
        let mut scratch = Vec::new();
        let trend = robust_trend(&col, mid, &mut scratch);
        for j in 0..31 {
            assert!(
                (trend(j) - f(j)).abs() < 1e-9,
                "mid {mid}, j {j}: {} vs {}",
                trend(j),
                f(j)
            );
        }
    }
}
