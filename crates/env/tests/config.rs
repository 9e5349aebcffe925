//! Scenario configuration: built-ins, files, and errors that name the field.

#![allow(clippy::needless_range_loop)] // grid tests index rows, columns and cells together

use gridnav_env::{ConfigError, Env, Goal, PlacementMethod, Scenario};

fn err(text: &str, json: bool) -> String {
    let r = if json {
        Scenario::from_json(text)
    } else {
        Scenario::from_toml(text)
    };
    r.expect_err("should be rejected").to_string()
}

#[test]
fn builtins_match_the_spec() {
    let d = Scenario::detection();
    assert_eq!((d.rows, d.cols, d.max_steps), (64, 64, 4000));
    assert!(d.terrain.enabled && d.detection.enabled && d.placement.true_target);
    assert_eq!(d.goal, Goal::FindTrueTarget);
    assert_eq!(d.placement.targets, 10);
    let s = Scenario::sweep();
    assert!(!s.terrain.enabled && !s.detection.enabled && !s.placement.true_target);
    assert_eq!(s.goal, Goal::ClearAll);
    assert_eq!(s.placement.method, PlacementMethod::TabuDisk);
    assert_eq!(s.caves.fill_probability, 0.45);
    for name in Scenario::BUILTIN {
        Scenario::builtin(name).unwrap().validate().unwrap();
    }
}

/// The ladder climbs: every rung is built in, named as it is listed, no smaller and no
/// easier (fewer targets, detection off before on at a size) than the one before, and its
/// top is the paper's scenario.
#[test]
fn the_ladder_climbs_to_the_papers_scenario() {
    let rungs: Vec<Scenario> = Scenario::LADDER
        .iter()
        .map(|&n| Scenario::builtin(n).unwrap_or_else(|| panic!("{n} is not built in")))
        .collect();
    for (name, s) in Scenario::LADDER.iter().zip(&rungs) {
        assert_eq!(&s.name, name);
        assert!(Scenario::BUILTIN.contains(name), "{name}");
        assert_eq!(s.goal, Goal::FindTrueTarget, "{name}");
        assert!(s.max_steps >= s.rows * s.cols / 4, "{name}: room to explore");
    }
    for pair in rungs.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        let hardness = |s: &Scenario| (s.rows, s.placement.targets, s.detection.enabled);
        assert!(
            a.rows < b.rows || (a.rows == b.rows && hardness(a) <= hardness(b)),
            "{} before {}",
            a.name,
            b.name
        );
    }
    assert_eq!(rungs.last().unwrap(), &Scenario::detection());
}

#[test]
fn round_trips_through_toml_and_json() {
    for s in [Scenario::detection(), Scenario::sweep()] {
        let t = toml::to_string(&s).unwrap();
        assert_eq!(Scenario::from_toml(&t).unwrap(), s);
        let j = serde_json::to_string(&s).unwrap();
        assert_eq!(Scenario::from_json(&j).unwrap(), s);
    }
}

#[test]
fn partial_files_take_defaults() {
    let s =
        Scenario::from_toml("name = \"big\"\nrows = 96\ncols = 80\n[placement]\nmethod = \"random-walk\"\n")
            .unwrap();
    assert_eq!((s.rows, s.cols), (96, 80));
    assert_eq!(s.placement.method, PlacementMethod::RandomWalk);
    assert_eq!(s.placement.targets, 10);
    let mut env = Env::new(s).unwrap();
    env.reset(1).unwrap();
}

#[test]
fn invalid_values_are_rejected_naming_the_field() {
    let cases = [
        ("rows = 8", "`rows`"),
        ("cols = 15", "`cols`"),
        ("[caves]\nfill_probability = 1.5", "caves.fill_probability"),
        ("[caves]\nfill_probability = -0.1", "caves.fill_probability"),
        ("[caves]\nfill_probability = nan", "caves.fill_probability"),
        (
            "[terrain]\nforest_probability = inf",
            "terrain.forest_probability",
        ),
        ("[placement]\ntargets = 5000", "placement.targets"),
        ("[placement]\ntargets = 0", "placement.targets"),
        ("[placement]\nmin_separation = -1.0", "placement.min_separation"),
        ("[placement]\nmax_separation = 4.0", "placement.max_separation"),
        (
            "[placement]\nmax_separation = 0.5\nmin_separation = 0.0",
            "placement.max_separation",
        ),
        (
            "[placement]\nmethod = \"random-walk\"\nmax_separation = 9.0",
            "placement.max_separation",
        ),
        (
            "[detection.meadow]\ntrue_a = nan\ntrue_b = 0.2\nfalse_b = 0.1",
            "detection.meadow.true_a",
        ),
        ("[rewards]\nstep = inf", "rewards.step"),
        ("max_steps = 0", "max_steps"),
        (
            "[caves]\nmin_free_fraction = 0.8\nmax_free_fraction = 0.5",
            "caves.min_free_fraction",
        ),
    ];
    for (text, field) in cases {
        let msg = err(text, false);
        assert!(
            msg.contains(field),
            "`{text}` gave `{msg}`, which does not name {field}"
        );
    }
}

#[test]
fn unknown_fields_and_wrong_types_are_rejected_naming_the_field() {
    let msg = err("[caves]\nfill_probabilty = 0.4", false);
    assert!(msg.contains("fill_probabilty") && msg.contains("caves"), "{msg}");
    let msg = err("colour = 3", false);
    assert!(msg.contains("colour"), "{msg}");
    let msg = err(r#"{"placement": {"targets": "ten"}}"#, true);
    assert!(msg.contains("placement.targets"), "{msg}");
    let msg = err(r#"{"goal": "win"}"#, true);
    assert!(msg.contains("goal"), "{msg}");
    let msg = err("rows = [", false);
    assert!(msg.contains("malformed"), "{msg}");
}

#[test]
fn files_and_names_resolve_with_clear_errors() {
    let dir = std::env::temp_dir().join(format!("gridnav-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("s.json");
    std::fs::write(&good, r#"{"name": "mine", "max_steps": 100}"#).unwrap();
    assert_eq!(Scenario::resolve(good.to_str().unwrap()).unwrap().max_steps, 100);
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "max_steps = -3").unwrap();
    let msg = Scenario::resolve(bad.to_str().unwrap()).unwrap_err().to_string();
    assert!(msg.contains("bad.toml") && msg.contains("max_steps"), "{msg}");
    assert!(matches!(
        Scenario::resolve("detectoin"),
        Err(ConfigError::UnknownScenario(_))
    ));
    let missing = Scenario::resolve("nowhere/x.toml").unwrap_err().to_string();
    assert!(missing.contains("cannot read"), "{missing}");
    let txt = dir.join("s.yaml");
    std::fs::write(&txt, "a: 1").unwrap();
    assert!(
        Scenario::resolve(txt.to_str().unwrap())
            .unwrap_err()
            .to_string()
            .contains(".toml")
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A map too large to hold in memory is refused by validation, before anything is
/// allocated (60000 x 60000 cells would need tens of gigabytes).
#[test]
fn huge_maps_are_refused_before_allocating() {
    let e = err("rows = 60000\ncols = 60000\n", false);
    assert!(e.contains("rows") && e.contains("cells"), "{e}");
    let e = err("rows = 4096\ncols = 2048\n", false);
    assert!(e.contains("8388608 cells"), "{e}");
    assert!(Scenario::from_toml("rows = 2048\ncols = 2048\n").is_ok());
}

/// `ROW,COL` reads back what `Display`'s numbers say; anything else is an error naming the
/// text, not a panic.
#[test]
fn positions_parse_from_row_comma_col() {
    use gridnav_env::Pos;
    assert_eq!("12,40".parse::<Pos>().unwrap(), Pos::new(12, 40));
    assert_eq!(" 3 , 0 ".parse::<Pos>().unwrap(), Pos::new(3, 0));
    for bad in ["12", "a,b", "-1,2", "1,2,3", ""] {
        let e = bad.parse::<Pos>().unwrap_err();
        assert!(e.to_string().contains(&format!("`{bad}`")), "{bad}: {e}");
    }
}

/// `placement.max_separation` is written only where it is set, so every scenario file,
/// suite and summary without it reads and hashes as before it existed; `near-16` keeps it.
#[test]
fn max_separation_is_written_only_where_set() {
    for name in Scenario::BUILTIN.into_iter().filter(|&n| n != "near-16") {
        let s = Scenario::builtin(name).unwrap();
        assert_eq!(s.placement.max_separation, None, "{name}");
        assert!(
            !serde_json::to_string(&s).unwrap().contains("max_separation"),
            "{name}"
        );
    }
    let near = Scenario::builtin("near-16").unwrap();
    let text = serde_json::to_string(&near).unwrap();
    assert!(text.contains("\"max_separation\":3.0"), "{text}");
    assert_eq!(Scenario::from_json(&text).unwrap(), near);
}
