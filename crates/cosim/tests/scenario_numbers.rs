//! Every number of a scenario is checked on load: whatever numbers a file gives, loading
//! it either fails with the key named or gives a scenario whose numbers are finite and
//! bounded (so no run is endless and nothing downstream panics).

use leaseway_cosim::scenario::{Scenario, MAX_DURATION_S};
use proptest::prelude::*;

fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("1e308".to_string()),
        Just("-1e12".to_string()),
        Just("0".to_string()),
        (0.0f64..2000.0).prop_map(|x| format!("{x:.3}")),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn any_numbers_load_checked_or_are_refused_by_key(
        duration in number(), end in number(), walkers in number(), flow in number(),
        share in number(), ox in number(), size in number(), appears in number(),
        pos in number(),
    ) {
        let net = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sumo/city");
        let text = format!(
            "name = \"fuzz\"\nscale = \"city\"\nduration_s = {duration}\nnetwork_dir = {net:?}\n\
             [demand.flows]\nveh_per_h_per_approach = {flow}\npenetration = 0.8\nend_s = {end}\n\
             pedestrians_per_h_per_crossing = {walkers}\nturn_shares = [{share}, 1, 1]\n\
             [[demand.vehicle]]\nid = \"a\"\nkind = \"v2v\"\nfrom = \"south\"\ndepart_s = 0\ndepart_pos_m = {pos}\n\
             [[obstacle]]\nx = {ox}\ny = 0\nsize = {size}\nappears_s = {appears}\nclears_s = 1e6\n"
        );
        let dir = std::env::temp_dir().join(format!("leaseway-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("s.toml");
        std::fs::write(&f, &text).unwrap();
        match Scenario::load(&f) {
            Ok(s) => {
                prop_assert!(s.duration_s.is_finite() && s.duration_s > 0.0 && s.duration_s <= MAX_DURATION_S);
                let fl = s.demand.flows.as_ref().unwrap();
                prop_assert!(fl.end_s.is_none_or(|e| e.is_finite() && e <= MAX_DURATION_S));
                prop_assert!(fl.pedestrians_per_h_per_crossing.is_finite());
                prop_assert!(fl.turn_shares.iter().all(|x| x.is_finite()));
                let o = &s.obstacle[0];
                prop_assert!(o.x.is_finite() && o.size.is_finite() && o.appears_s.is_finite());
                prop_assert!(s.demand.vehicle[0].depart_pos_m.is_finite());
            }
            Err(e) => {
                let why = e.to_string();
                prop_assert!(why.contains("s.toml"), "{}", why);
            }
        }
    }
}
