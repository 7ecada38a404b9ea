//! `[[post]]` tables: a pass name and its parameters, handed to the post stage's parser.

use std::path::Path;

use super::doc::{Ctx, Seg};
use crate::io::error::SceneError;
use crate::model::post::PostPass;
use Seg::{I, K};

/// `[[post]]` tables: `pass = "NAME"` plus the pass's parameters (numbers, strings, colours
/// as [r, g, b]); a `library` path is relative to the scene's folder `dir`, as every file
/// a scene names.
pub(super) fn post_passes(ctx: &Ctx, dir: &Path, tables: &[toml::Table]) -> Result<Vec<PostPass>, SceneError> {
    let mut out = Vec::new();
    for (i, t) in tables.iter().enumerate() {
        let name = match t.get("pass") {
            Some(toml::Value::String(s)) => s.clone(),
            _ => return Err(ctx.err(&[K("post"), I(i)], "expected `pass = \"NAME\"` (gaussian, bilateral, joint-bilateral, denoise, harris, harris-overlay, canny, edges-overlay)")),
        };
        let mut params = Vec::new();
        for (k, v) in t.iter().filter(|(k, _)| k.as_str() != "pass") {
            let s = match v {
                toml::Value::String(s) if k == "library" => dir.join(s).display().to_string(),
                toml::Value::String(s) => s.clone(),
                toml::Value::Integer(n) => n.to_string(),
                toml::Value::Float(x) => x.to_string(),
                toml::Value::Array(a) => a.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(";"),
                other => {
                    return Err(ctx.err(
                        &[K("post"), I(i), K("pass")],
                        format!("post pass \"{name}\": `{k}` = {other} is not a number, a name or [r, g, b]"),
                    ));
                }
            };
            params.push((k.clone(), s));
        }
        out.push(crate::post::pipeline::build(&name, &params).map_err(|e| ctx.err(&[K("post"), I(i), K("pass")], e))?);
    }
    Ok(out)
}
