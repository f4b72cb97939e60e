//! The checks a glTF document passes before it reaches the `gltf` crate, which panics on some
//! malformed files instead of refusing them (an accessor index past the accessors in its own
//! validation, an index accessor of a float type in its reader). Every reference between
//! objects is checked against the arrays it points into, every enum against its values, every
//! accessor against the bytes its view holds, and the node graph is checked to be a forest:
//! no node is its own ancestor and none has two parents.

use serde_json::Value;

/// The JSON of a glTF file: the text of a `.gltf`, or the JSON chunk of a GLB.
pub(crate) fn json_of(bytes: &[u8]) -> Result<Value, String> {
    let text = if bytes.starts_with(b"glTF") {
        let u32_at = |i: usize| {
            bytes.get(i..i + 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
        };
        let (Some(len), Some(kind)) = (u32_at(12), u32_at(16)) else {
            return Err("a GLB shorter than its header".into());
        };
        if kind != 0x4E4F_534A {
            return Err("a GLB whose first chunk is not JSON".into());
        }
        bytes.get(20..20usize.saturating_add(len)).ok_or("a GLB whose JSON chunk is cut short")?
    } else {
        bytes
    };
    serde_json::from_slice(text).map_err(|e| format!("its JSON does not parse: {e}"))
}

fn array<'a>(root: &'a Value, key: &str) -> &'a [Value] {
    root.get(key).and_then(Value::as_array).map_or(&[], Vec::as_slice)
}

/// `v[key]` as an index, if present: a non-negative integer.
fn index(v: &Value, key: &str, what: &str) -> Result<Option<usize>, String> {
    match v.get(key) {
        None => Ok(None),
        Some(x) => x
            .as_u64()
            .map(|i| Some(i as usize))
            .ok_or_else(|| format!("{what}: `{key}` is {x}, not an index")),
    }
}

/// `v[key]` as a length or offset (0 when absent).
fn size(v: &Value, key: &str, what: &str) -> Result<u64, String> {
    Ok(index(v, key, what)?.unwrap_or(0) as u64)
}

fn within(i: usize, len: usize, what: &str, into: &str) -> Result<(), String> {
    if i < len { Ok(()) } else { Err(format!("{what} refers to {into} {i}, of {len}")) }
}

/// Bytes per component of a glTF component type, `None` for an unknown type.
fn component_bytes(t: u64) -> Option<u64> {
    match t {
        5120 | 5121 => Some(1),
        5122 | 5123 => Some(2),
        5125 | 5126 => Some(4),
        _ => None,
    }
}

/// Components per element of an accessor type, `None` for an unknown type.
fn components(t: &str) -> Option<u64> {
    Some(match t {
        "SCALAR" => 1,
        "VEC2" => 2,
        "VEC3" => 3,
        "VEC4" | "MAT2" => 4,
        "MAT3" => 9,
        "MAT4" => 16,
        _ => return None,
    })
}

/// Checks the document's references, enums, accessor bounds and node graph (see the module
/// docs); the error says which object is wrong and how.
pub(crate) fn check_document(root: &Value) -> Result<(), String> {
    let (buffers, views, accessors) =
        (array(root, "buffers"), array(root, "bufferViews"), array(root, "accessors"));
    let (meshes, nodes, materials) =
        (array(root, "meshes"), array(root, "nodes"), array(root, "materials"));
    for (i, v) in views.iter().enumerate() {
        let what = format!("bufferView {i}");
        let b = index(v, "buffer", &what)?.ok_or(format!("{what} names no buffer"))?;
        within(b, buffers.len(), &what, "buffer")?;
        let end = size(v, "byteOffset", &what)?.saturating_add(size(v, "byteLength", &what)?);
        let buffer_len = size(&buffers[b], "byteLength", &format!("buffer {b}"))?;
        if end > buffer_len {
            return Err(format!("{what} ends at byte {end}, past its buffer's {buffer_len}"));
        }
    }
    for (i, a) in accessors.iter().enumerate() {
        let what = format!("accessor {i}");
        let ct = a.get("componentType").and_then(Value::as_u64);
        let bytes =
            ct.and_then(component_bytes).ok_or(format!("{what}: unknown componentType {ct:?}"))?;
        let ty = a.get("type").and_then(Value::as_str).unwrap_or("");
        let n = components(ty).ok_or(format!("{what}: unknown type {ty:?}"))?;
        let count = size(a, "count", &what)?;
        // an empty accessor reads nothing (some exporters write them for empty primitives)
        let Some(view) = index(a, "bufferView", &what)?.filter(|_| count > 0) else { continue };
        within(view, views.len(), &what, "bufferView")?;
        let element = bytes * n;
        let stride = size(&views[view], "byteStride", &format!("bufferView {view}"))?.max(element);
        let end = size(a, "byteOffset", &what)?
            .saturating_add(stride.saturating_mul(count - 1))
            .saturating_add(element);
        let view_len = size(&views[view], "byteLength", &format!("bufferView {view}"))?;
        if end > view_len {
            return Err(format!("{what} reads to byte {end}, past its view's {view_len}"));
        }
    }
    let accessor_of = |i: usize| -> (u64, &str) {
        let a = &accessors[i];
        (
            a.get("componentType").and_then(Value::as_u64).unwrap_or(0),
            a.get("type").and_then(Value::as_str).unwrap_or(""),
        )
    };
    for (m, mesh) in meshes.iter().enumerate() {
        for (k, prim) in array(mesh, "primitives").iter().enumerate() {
            let what = format!("mesh {m} primitive {k}");
            if let Some(attributes) = prim.get("attributes").and_then(Value::as_object) {
                for (name, a) in attributes {
                    let a = a.as_u64().ok_or(format!("{what}: attribute {name} is no index"))?;
                    within(a as usize, accessors.len(), &what, "accessor")?;
                    if name == "POSITION" && accessor_of(a as usize) != (5126, "VEC3") {
                        return Err(format!("{what}: POSITION is not 3 floats per vertex"));
                    }
                    // the reader knows floats and normalised bytes and shorts, and nothing else
                    if name.starts_with("TEXCOORD_")
                        && !matches!(accessor_of(a as usize), (5126 | 5121 | 5123, "VEC2"))
                    {
                        return Err(format!(
                            "{what}: {name} is not 2 floats, bytes or shorts per vertex"
                        ));
                    }
                }
            }
            for target in array(prim, "targets") {
                for a in target.as_object().into_iter().flat_map(|o| o.values()) {
                    let a = a.as_u64().ok_or(format!("{what}: a morph target is no index"))?;
                    within(a as usize, accessors.len(), &what, "accessor")?;
                }
            }
            if let Some(ix) = index(prim, "indices", &what)? {
                within(ix, accessors.len(), &what, "accessor")?;
                let (ct, ty) = accessor_of(ix);
                if !matches!(ct, 5121 | 5123 | 5125) || ty != "SCALAR" {
                    return Err(format!(
                        "{what}: its indices are {ty} of componentType {ct}, not unsigned integers"
                    ));
                }
            }
            if let Some(mat) = index(prim, "material", &what)? {
                within(mat, materials.len(), &what, "material")?;
            }
            if let Some(mode) = index(prim, "mode", &what)?
                && mode > 6
            {
                return Err(format!("{what}: unknown mode {mode}"));
            }
        }
    }
    check_textures(root, views.len())?;
    let parent = check_node_graph(nodes, meshes.len())?;
    for (s, scene) in array(root, "scenes").iter().enumerate() {
        for n in array(scene, "nodes") {
            let n = n.as_u64().ok_or(format!("scene {s}: a node is no index"))? as usize;
            within(n, nodes.len(), &format!("scene {s}"), "node")?;
            if let Some(p) = parent[n] {
                return Err(format!("node {n} is a root of scene {s} and a child of node {p}"));
            }
        }
    }
    if let Some(s) = index(root, "scene", "the document")? {
        within(s, array(root, "scenes").len(), "the document's `scene`", "scene")?;
    }
    Ok(())
}

/// The references a base colour texture follows, each in range, and the enums the reader
/// unwraps: a material's `baseColorTexture`, a texture's image and sampler, an image's buffer
/// view (with its MIME type) or URI, a sampler's wrap modes.
fn check_textures(root: &Value, views: usize) -> Result<(), String> {
    let (textures, images, samplers) =
        (array(root, "textures"), array(root, "images"), array(root, "samplers"));
    for (m, mat) in array(root, "materials").iter().enumerate() {
        let what = format!("material {m}");
        if let Some(info) = mat.get("pbrMetallicRoughness").and_then(|p| p.get("baseColorTexture"))
        {
            let t = index(info, "index", &what)?
                .ok_or(format!("{what}: its baseColorTexture names no texture"))?;
            within(t, textures.len(), &what, "texture")?;
            if let Some(set) = index(info, "texCoord", &what)?
                && set > 255
            {
                return Err(format!("{what}: texCoord {set} is not a texture coordinate set"));
            }
        }
    }
    for (t, texture) in textures.iter().enumerate() {
        let what = format!("texture {t}");
        if let Some(i) = index(texture, "source", &what)? {
            within(i, images.len(), &what, "image")?;
        }
        if let Some(sm) = index(texture, "sampler", &what)? {
            within(sm, samplers.len(), &what, "sampler")?;
        }
    }
    for (i, image) in images.iter().enumerate() {
        let what = format!("image {i}");
        match index(image, "bufferView", &what)? {
            Some(v) => {
                within(v, views, &what, "bufferView")?;
                if !image.get("mimeType").is_some_and(Value::is_string) {
                    return Err(format!("{what} is in a buffer view but has no mimeType"));
                }
            }
            None if !image.get("uri").is_some_and(Value::is_string) => {
                return Err(format!("{what} has neither a uri nor a bufferView"));
            }
            None => {}
        }
    }
    for (i, sampler) in samplers.iter().enumerate() {
        for key in ["wrapS", "wrapT"] {
            if let Some(w) = sampler.get(key)
                && !matches!(w.as_u64(), Some(33071 | 33648 | 10497))
            {
                return Err(format!("sampler {i}: unknown {key} {w}"));
            }
        }
        for (key, known) in [
            ("magFilter", &[9728, 9729][..]),
            ("minFilter", &[9728, 9729, 9984, 9985, 9986, 9987][..]),
        ] {
            if let Some(f) = sampler.get(key)
                && !f.as_u64().is_some_and(|f| known.contains(&f))
            {
                return Err(format!("sampler {i}: unknown {key} {f}"));
            }
        }
    }
    Ok(())
}

/// The nodes form a forest: every child and mesh reference is in range, no node has two
/// parents and none is its own ancestor. Gives each node's parent.
fn check_node_graph(nodes: &[Value], meshes: usize) -> Result<Vec<Option<usize>>, String> {
    let mut parent: Vec<Option<usize>> = vec![None; nodes.len()];
    for (i, node) in nodes.iter().enumerate() {
        let what = format!("node {i}");
        if let Some(m) = index(node, "mesh", &what)? {
            within(m, meshes, &what, "mesh")?;
        }
        for c in array(node, "children") {
            let c = c.as_u64().ok_or(format!("{what}: a child is no index"))? as usize;
            within(c, nodes.len(), &what, "node")?;
            if c == i {
                return Err(format!("node {i} is its own child"));
            }
            if let Some(p) = parent[c] {
                return Err(format!("node {c} has two parents, nodes {p} and {i}"));
            }
            parent[c] = Some(i);
        }
    }
    // with one parent each, a cycle is a walk up that comes back to a node of the same walk;
    // each node is walked over once (0: not seen, 1: on this walk, 2: leads to a root)
    let mut state = vec![0u8; nodes.len()];
    for start in 0..nodes.len() {
        let mut path = Vec::new();
        let mut at = Some(start);
        while let Some(n) = at {
            match state[n] {
                2 => break,
                1 => {
                    return Err(format!(
                        "node {n} is its own ancestor (the node graph has a cycle)"
                    ));
                }
                _ => {
                    state[n] = 1;
                    path.push(n);
                    at = parent[n];
                }
            }
        }
        for n in path {
            state[n] = 2;
        }
    }
    Ok(parent)
}
