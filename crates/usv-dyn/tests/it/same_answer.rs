//! Same answer everywhere: a scenario's result is bit-for-bit the same whether it runs alone or
//! in a batch, whatever the batch size, its position in the batch and the thread count; and a
//! strict-barrier run that stops early fails alone exactly as in a batch, without touching its
//! neighbours.

use crate::common::fingerprint;
use usv_dyn::batch::run_batch;
use usv_dyn::spec::{ControllerSpec, ScenarioSpec};
use usv_dyn::UsvError;

/// Paper scenarios made different from each other (initial state, a gain), 2 s each.
fn scenario(k: usize) -> ScenarioSpec {
    let mut s = ScenarioSpec::paper();
    s.duration = 2.0;
    let f = k as f64;
    s.initial.eta[0] += 0.01 * f;
    s.initial.nu[2] -= 0.003 * f;
    if let ControllerSpec::Blf(b) = &mut s.controller {
        b.k2[0] += 0.05 * f;
    }
    s
}

/// Each scenario alone, and in batches `(size, threads, offset)`: the batch holds scenarios
/// `offset, offset + 1, ...` (mod 5), so each lands at several positions.
fn check_batches(combos: &[(usize, usize, usize)]) {
    let alone: Vec<Vec<u64>> = (0..5)
        .map(|k| fingerprint(&scenario(k).run(false, None).unwrap()))
        .collect();
    // The five scenarios differ from each other (else the test could not see a mix-up).
    for a in 0..5 {
        for b in a + 1..5 {
            assert_ne!(alone[a], alone[b], "scenarios {a} and {b} coincide");
        }
    }
    for &(size, threads, offset) in combos {
        let ids: Vec<usize> = (0..size).map(|i| (i + offset) % 5).collect();
        let specs: Vec<ScenarioSpec> = ids.iter().map(|&k| scenario(k)).collect();
        let out = run_batch(&specs, threads, false, None, None).unwrap();
        for (pos, (k, r)) in ids.iter().zip(&out).enumerate() {
            let r = r.as_ref().unwrap();
            assert_eq!(
                fingerprint(r),
                alone[*k],
                "scenario {k} at position {pos} of {size}, {threads} thread(s)"
            );
        }
    }
}

const SIZES: [usize; 4] = [1, 3, 8, 13];

/// Every size on one and two threads, each at an offset of its own: every scenario at several
/// positions (a representative mix; the whole product is the ignored test below).
#[test]
fn alone_or_in_any_batch_position_size_and_thread_count_bit_for_bit() {
    let combos: Vec<_> = SIZES
        .iter()
        .enumerate()
        .flat_map(|(i, &size)| [(size, 1, i % 5), (size, 2, (i + 2) % 5)])
        .collect();
    check_batches(&combos);
}

/// The whole product of sizes, thread counts and offsets. `.ci/run` runs it after the README's
/// `cargo test` (same build): `cargo test --test it -- --ignored _exhaustive`.
#[test]
#[ignore = "exhaustive sweep, run by .ci/run"]
fn every_batch_position_size_and_thread_count_exhaustive() {
    let mut combos = Vec::new();
    for size in SIZES {
        for threads in [1, 2] {
            for offset in 0..5 {
                combos.push((size, threads, offset));
            }
        }
    }
    check_batches(&combos);
}

#[test]
fn a_run_that_stops_early_fails_the_same_alone_and_in_a_batch() {
    // Strict barrier from the paper's start: z1[2] leaves its bound at t = 0.059 s.
    let mut strict = scenario(0);
    if let ControllerSpec::Blf(b) = &mut strict.controller {
        b.barrier = usv_dyn::spec::BarrierKind::Strict;
    }
    let alone = strict.run(false, None).unwrap_err();
    let UsvError::ConstraintViolated { t, value, .. } = alone else {
        panic!("expected a constraint exit, got {alone:?}")
    };
    let specs = vec![scenario(1), strict.clone(), scenario(2), strict];
    let out = run_batch(&specs, 2, false, None, None).unwrap();
    for pos in [1, 3] {
        match &out[pos] {
            Err(UsvError::ConstraintViolated { t: t2, value: v2, .. }) => {
                assert_eq!((t.to_bits(), value.to_bits()), (t2.to_bits(), v2.to_bits()));
            }
            other => panic!("position {pos}: expected the same constraint exit, got {other:?}"),
        }
    }
    assert_eq!(
        fingerprint(out[0].as_ref().unwrap()),
        fingerprint(&scenario(1).run(false, None).unwrap())
    );
    assert_eq!(
        fingerprint(out[2].as_ref().unwrap()),
        fingerprint(&scenario(2).run(false, None).unwrap())
    );
}
