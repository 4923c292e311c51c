//! The names under which the co-simulation holds a lost physical car's blocks for it.

/// The name of the obstacle that stands in the co-simulation for physical car `id`
/// while its states are stale.
pub fn stand_in_name(id: &str) -> String {
    format!("lost:{id}")
}

/// What every lease owner standing in for car `id` starts with (the obstacle's name,
/// then `~` and the path it holds: `lost:qcar10` is not `lost:qcar1`'s).
pub fn stand_in_prefix(id: &str) -> String {
    format!("{}~", stand_in_name(id))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_cars_stand_in_prefix_is_not_anothers() {
        assert!(
            !format!("{}s0-left", stand_in_prefix("qcar10")).starts_with(&stand_in_prefix("qcar1"))
        );
    }
}
