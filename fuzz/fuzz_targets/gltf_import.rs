//! The glTF importer on arbitrary bytes (seed the corpus with the `.glb` files of
//! tests/data/gltf): it must return Ok or an error, never panic or hang; an imported file is
//! also evaluated and deformed at a few times.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let opts = bake::io::gltf::InstanceOptions {
        name: "fuzz".into(),
        transform: glam::DMat4::IDENTITY,
        parent: None,
        clip: bake::io::gltf::ClipChoice::First,
        time_offset: 0.0,
        speed: 1.0,
        mode: bake::anim::Extrapolation::Loop,
        rotation: bake::anim::RotationMode::Slerp,
        skinning: bake::model::rig::SkinningMethod::Linear,
        material_override: None,
        multiscatter: false,
    };
    if let Ok(imp) = bake::io::gltf::import_slice(data, &opts) {
        let anim = bake::anim::Animation { nodes: imp.nodes, ..Default::default() };
        for t in [0.0, 0.37, 1.5] {
            let pose = anim.evaluate(t);
            for o in &imp.objects {
                let _ = bake::rig::deform(o, &pose);
            }
        }
    }
});
