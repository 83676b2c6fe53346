//! Groups and the train/validation split: a whole episode or trajectory point goes to one
//! side (the module docs of `generate` give the rule).

use rand::Rng;

use crate::dataset::Split;
use crate::error::AllocatorError;
use crate::generator_config::GeneratorConfig;

use super::sampling::{TAG_SPLIT, stream};

/// Group sizes (samples per horizon), random episodes first, then educated points.
pub(super) fn group_sizes(cfg: &GeneratorConfig) -> Vec<u32> {
    let chunks = |total: u32, per: u32| {
        let per = per.max(1);
        let n = total.div_ceil(per);
        (0..n).map(move |i| per.min(total - i * per))
    };
    chunks(cfg.random_samples(), cfg.random.evolution_steps)
        .chain(chunks(
            cfg.educated_samples(),
            cfg.educated.samples_per_point,
        ))
        .collect()
}

/// The groups of a generation, indexed by group id: (samples per horizon, split). Cheap (no
/// solve): shows what split a configuration gets.
pub fn plan_groups(cfg: &GeneratorConfig) -> Result<Vec<(u32, Split)>, AllocatorError> {
    cfg.validate()?;
    let sizes = group_sizes(cfg);
    let splits = assign_splits(cfg, &sizes);
    Ok(sizes.into_iter().zip(splits).collect())
}

/// The split of every group (module docs: seeded shuffle, first fit, one closer step).
pub(super) fn assign_splits(cfg: &GeneratorConfig, sizes: &[u32]) -> Vec<Split> {
    let n = sizes.len();
    let mut order: Vec<usize> = (0..n).collect();
    let mut rng = stream(cfg.seed, TAG_SPLIT, 0);
    // Fisher–Yates with our own index draw (portable, no rand shuffle internals).
    for i in (1..n).rev() {
        let j = (rng.random::<u64>() % (i as u64 + 1)) as usize;
        order.swap(i, j);
    }
    let target = i64::from(cfg.validation_target());
    let mut split = vec![Split::Train; n];
    let mut count = 0i64;
    for &g in &order {
        let s = i64::from(sizes[g]);
        if count + s <= target {
            split[g] = Split::Validation;
            count += s;
        }
    }
    if let Some(&g) = order.iter().find(|&&g| {
        split[g] == Split::Train
            && (count + i64::from(sizes[g]) - target).abs() < (count - target).abs()
    }) {
        split[g] = Split::Validation;
    }
    if n >= 2 {
        if split.iter().all(|&s| s == Split::Train) {
            split[order[0]] = Split::Validation;
        } else if split.iter().all(|&s| s == Split::Validation) {
            split[order[n - 1]] = Split::Train;
        }
    }
    split
}
