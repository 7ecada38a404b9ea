//! Property tests: random TOML documents (built from the real keys, random values and
//! random structure, plus raw text mutations) never panic the scene loader; they load or
//! fail with a located error.

use proptest::prelude::*;

const KEYS: &[&str] = &[
    "output",
    "render",
    "camera",
    "material",
    "mesh",
    "node",
    "environment",
    "path",
    "formats",
    "resolution",
    "frames",
    "fps",
    "png_depth",
    "exr_precision",
    "spp",
    "max_depth",
    "rr_depth",
    "seed",
    "sampler",
    "light_sampling",
    "tonemap",
    "exposure",
    "position",
    "look_at",
    "up",
    "vfov",
    "transform",
    "parent",
    "track",
    "name",
    "albedo",
    "emission",
    "emission_strength",
    "file",
    "shape",
    "subdivisions",
    "flip_normals",
    "smooth",
    "translation",
    "rotation",
    "scale",
    "matrix",
    "euler",
    "order",
    "quaternion",
    "axis",
    "angle",
    "radiance",
    "property",
    "keys",
    "time",
    "value",
    "interpolation",
    "ease",
    "extrapolation",
    "points",
    "through",
    "start",
    "end",
    "speed",
    "align_to",
    "in_tangent",
    "out_tangent",
    "time_unit",
    "rotation_interpolation",
];

fn value() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        any::<i64>().prop_map(|v| v.to_string()),
        any::<f64>().prop_map(|v| if v.is_finite() { format!("{v:?}") } else { "nan".into() }),
        Just("inf".to_string()),
        Just("-0.0".to_string()),
        any::<bool>().prop_map(|b| b.to_string()),
        "[a-z\\-]{0,8}".prop_map(|s| format!("\"{s}\"")),
        prop::sample::select(vec![
            "\"sphere\"",
            "\"plane\"",
            "\"cube\"",
            "\"linear\"",
            "\"squad\"",
            "\"XYZ\"",
            "\"0..3\"",
            "\"o/{frame}.png\"",
            "\"x.obj\""
        ])
        .prop_map(String::from),
    ];
    leaf.prop_recursive(3, 16, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..5).prop_map(|v| format!("[{}]", v.join(", "))),
            prop::collection::vec((prop::sample::select(KEYS), inner), 0..4).prop_map(|kv| format!(
                "{{ {} }}",
                kv.iter().map(|(k, v)| format!("{k} = {v}")).collect::<Vec<_>>().join(", ")
            )),
        ]
    })
}

fn document() -> impl Strategy<Value = String> {
    let line = prop_oneof![
        (prop::sample::select(KEYS), value()).prop_map(|(k, v)| format!("{k} = {v}")),
        prop::sample::select(KEYS).prop_map(|k| format!("[{k}]")),
        prop::sample::select(KEYS).prop_map(|k| format!("[[{k}]]")),
        (prop::sample::select(KEYS), prop::sample::select(KEYS)).prop_map(|(a, b)| format!("[[{a}.{b}]]")),
        (prop::sample::select(KEYS), prop::sample::select(KEYS)).prop_map(|(a, b)| format!("[{a}.{b}]")),
    ];
    prop::collection::vec(line, 0..24).prop_map(|l| l.join("\n"))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn random_documents_never_panic_and_errors_are_located(doc in document()) {
        if let Err(e) = bake::io::load_scene_str(std::path::Path::new("/nonexistent/p.toml"), &doc) {
            prop_assert!(!e.message.is_empty());
            // Every error in a document's text names a line and column inside it, and the
            // message shows that line under it.
            let (line, col) = e.line_col.ok_or_else(|| TestCaseError::fail(format!("unlocated: {e}")))?;
            let lines = doc.lines().count().max(1);
            prop_assert!(line >= 1 && line <= lines + 1 && col >= 1, "{line}:{col} outside the document: {e}");
            let shown = e.to_string();
            prop_assert!(shown.starts_with(&format!("/nonexistent/p.toml:{line}:{col}: ")), "{shown}");
            prop_assert!(shown.lines().count() >= 3, "no source line shown: {shown}");
        }
    }

    #[test]
    fn mutated_real_scenes_never_panic(cut in 0usize..4000, junk in "[\\[\\]{}=\", .a-z0-9\\n-]{0,12}") {
        for name in ["cornell-box/cornell-box.toml", "flythrough/flythrough.toml"] {
            let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name);
            let text = std::fs::read_to_string(&path).unwrap();
            let mut at = cut.min(text.len());
            while !text.is_char_boundary(at) { at -= 1; }
            let doc = format!("{}{}{}", &text[..at], junk, &text[at..]);
            if let Err(e) = bake::io::load_scene_str(&path, &doc) {
                // Problems in the text are located; a referenced file that cannot be read is
                // located at the key that names it.
                prop_assert!(e.line_col.is_some(), "unlocated: {e}");
            }
        }
    }
}
