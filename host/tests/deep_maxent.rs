//! Deep maximum entropy IRL on Levine's objectworld, through the public API.

use hwirl::Mdp;
use hwirl::eval::{ObjectworldConfig, objectworld};
use hwirl::learn::{
    DeepMaxEnt, DeepMaxEntConfig, Learner, LearnerConfigs, MaxEntConfig, Problem, deep_maxent,
    maxent,
};
use hwirl::solve::{PolicyRef, empirical_zeta};

/// One objectworld (seed 1), whose true reward is an AND of two distance indicators that no
/// linear reward on those indicators expresses: from the same 32 short demonstrations the
/// network's policy loses less value than linear maximum entropy IRL's. One instance, as a
/// regression pin; `hwirl bench-irl` measures the learners over seeds (README).
#[test]
fn on_one_objectworld_the_network_beats_the_linear_reward() {
    let world = objectworld(&ObjectworldConfig::default(), 1).unwrap();
    let (expert, optimal) = world.optimal().unwrap();
    let na = world.mdp.num_actions();
    let demos = world.demonstrate(&expert, 32, 40, 9);
    let zeta_e = empirical_zeta(
        demos.iter().cloned(),
        na,
        world.mdp.num_pairs(),
        world.gamma,
    )
    .unwrap();
    let mu_e = world.features.expectation(&zeta_e);
    let problem = Problem::new(&world.mdp, &world.features, &mu_e, world.gamma).with_demos(&demos);
    let evd = |policy: &[u8]| optimal - world.value(PolicyRef::Deterministic(policy));
    let deep = deep_maxent(&problem, &DeepMaxEntConfig::default()).unwrap();
    let linear = maxent(&problem, &MaxEntConfig::default()).unwrap();
    let (d, l) = (evd(&deep.policy), evd(&linear.policy));
    eprintln!("objectworld EVD: deep-maxent {d:.4}, maxent {l:.4}, optimal {optimal:.4}");
    assert!(
        d < 0.5 * l,
        "deep-maxent EVD {d} is not below half maxent's {l}"
    );
    // Through the registry too, with its settings section: the reward is its table.
    let learned = DeepMaxEnt
        .learn(&problem, &LearnerConfigs::default())
        .unwrap();
    assert_eq!(learned.policy, deep.policy);
    assert!(learned.w.is_none());
    assert_eq!(learned.reward(&world.features), Some(deep.reward));
}

/// On the vehicle (issue 27 §3): `hwirl export --train-style LM3 --learner deep-maxent
/// --with-reward` as a library call. The image's reward section is the network's reward
/// table (it has no weights `w`), quantized to int16; its worst error is within the
/// quantizer's bound (half a code step, `max |r| / 32767 / 2`: measured 1.53e-5 of
/// `max |r|` at 30 epochs), and the optimal policy of the dequantized table agrees with the
/// f64 reward's on every state (measured 100%; pinned at 99.9%; README "On the vehicle").
/// A projection section is refused: there is no `w`.
#[test]
fn a_deep_maxent_image_holds_its_quantized_reward_table() {
    use hwirl::core::image::{EXAMPLE_SECRET_KEY, SigningKey, ValidImage};
    use hwirl::core::style::Style;
    use hwirl::experiment::{ExperimentConfig, Expert, ExportConfig, train};
    use hwirl::image::ExportError;
    use hwirl::names::Named;

    let mut config = ExperimentConfig::default();
    config.learner = hwirl::learn::LearnerRef::from_name("deep-maxent").unwrap();
    // The settings README's "On the vehicle" measured: the plain network (the first
    // defaults), 30 epochs.
    let mut deep = DeepMaxEntConfig::plain();
    deep.epochs = 30;
    config.learn.set(deep).unwrap();
    let trained = train(&config, &Expert::Style(Style::LM3), true).unwrap();
    let table = trained
        .learned
        .table
        .clone()
        .expect("a non-linear reward table");
    assert!(trained.learned.w.is_none());
    let key = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
    let dir = std::env::temp_dir().join(format!("hwirl-deep-export-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let request = ExportConfig {
        name: "LM3",
        sequence: 1,
        version: Default::default(),
        with_projection: false,
        with_reward: true,
    };
    let exported = trained
        .export(&request, &key, &dir.join("lm3.hwi"))
        .unwrap();
    let image = ValidImage::validate(&exported.bytes, &key.verifying_key()).unwrap();
    assert!(image.projection().is_none());
    let section = image.reward().expect("a reward section");
    // The section records the discount and the form the table was learned with.
    let origin = section.origin().expect("encoding 1");
    assert_eq!(origin.discount, config.gamma as f32);
    assert_eq!(origin.form, hwirl::core::projection::RewardForm::NonLinear);
    // The section is the table's quantization: every pair within the bound.
    let q = exported.quantization.reward.unwrap();
    let max_abs = table.iter().fold(0.0f64, |m, r| m.max(r.abs()));
    assert_eq!(q.max_abs, max_abs);
    let dequantized = hwirl::image::dequantized_reward(&section);
    for (d, r) in dequantized.iter().zip(&table) {
        assert!((d - r).abs() <= q.bound * 1.001, "{d} against {r}");
    }
    let check = trained.reward_quantization(&exported).unwrap().unwrap();
    eprintln!("deep-maxent LM3 reward section: {check:?}");
    assert!(check.relative_error <= 0.5 / 32_767.0 * 1.001, "{check:?}");
    assert!(check.policy_agreement >= 0.999, "{check:?}");
    // No projection for a non-linear reward.
    let e = trained
        .export(
            &ExportConfig {
                with_projection: true,
                ..request
            },
            &key,
            &dir.join("refused.hwi"),
        )
        .unwrap_err();
    assert!(matches!(e, ExportError::NotLinear(_)), "{e:?}");
    assert!(e.to_string().contains("no weights w"), "{e}");
    assert!(!dir.join("refused.hwi").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// For a linear learner the reward section is `phi . w`, byte for byte as before the
/// non-linear table was added.
#[test]
fn a_linear_reward_section_is_phi_w() {
    use hwirl::core::image::{EXAMPLE_SECRET_KEY, SigningKey};
    use hwirl::core::style::Style;
    use hwirl::experiment::{ExperimentConfig, Expert, ExportConfig, train};
    use hwirl::image::{ExportInput, build_image};

    let trained = train(
        &ExperimentConfig::default(),
        &Expert::Style(Style::LN),
        true,
    )
    .unwrap();
    let key = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
    let path = std::env::temp_dir().join(format!("hwirl-linear-export-{}.hwi", std::process::id()));
    let exported = trained
        .export(
            &ExportConfig {
                name: "LN",
                sequence: 2,
                version: Default::default(),
                with_projection: false,
                with_reward: true,
            },
            &key,
            &path,
        )
        .unwrap();
    std::fs::remove_file(&path).unwrap();
    let reward = trained
        .features
        .reward(trained.learned.w.as_deref().unwrap());
    let fingerprint = trained.fingerprint("LN").unwrap();
    let input: ExportInput<'_> = trained.export_input("LN", 2, fingerprint, None, Some(&reward));
    assert_eq!(exported.bytes, build_image(&input, &key).unwrap().bytes);
    let check = trained.reward_quantization(&exported).unwrap().unwrap();
    assert!(check.policy_agreement >= 0.99, "{check:?}");
}
