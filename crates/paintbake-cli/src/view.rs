//! `paintbake view IN.glb [--port N]`: a local page to look at a baked asset.
//!
//! A small HTTP server on 127.0.0.1 maps `/` to the viewer page (tools/viewer), `/three/`
//! to the three.js that npm installed beside it (no CDN), `/shaders/` to the runtime
//! shaders and their three.js plugin, and `/asset.glb` to the asset. It prints the URL once
//! it is listening and serves until stopped.

use std::path::{Component, Path, PathBuf};

use anyhow::Context;

/// Where the viewer's files are: `--viewer-dir`, `$PAINTBAKE_VIEWER_DIR`, or the source
/// tree this binary was built from.
pub fn viewer_root(explicit: Option<PathBuf>) -> PathBuf {
    explicit
        .or_else(|| std::env::var_os("PAINTBAKE_VIEWER_DIR").map(PathBuf::from))
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools/viewer"))
}

/// Maps a request path to a file, refusing anything that climbs out of its folder.
fn resolve(url: &str, viewer: &Path, shaders: &Path, asset: &Path) -> Option<PathBuf> {
    let path = url.split(['?', '#']).next().unwrap_or("/");
    if path == "/asset.glb" {
        return Some(asset.to_path_buf());
    }
    let (base, rest) = if let Some(rest) = path.strip_prefix("/three/") {
        (viewer.join("node_modules/three"), rest)
    } else if let Some(rest) = path.strip_prefix("/shaders/") {
        (shaders.to_path_buf(), rest)
    } else if path == "/" {
        (viewer.to_path_buf(), "index.html")
    } else {
        (viewer.to_path_buf(), path.trim_start_matches('/'))
    };
    let relative = Path::new(rest);
    if relative
        .components()
        .any(|c| !matches!(c, Component::Normal(_)))
    {
        return None;
    }
    Some(base.join(relative))
}

fn content_type(path: &Path) -> &'static str {
    match path.extension().and_then(|e| e.to_str()) {
        Some("html") => "text/html; charset=utf-8",
        Some("js") | Some("mjs") => "text/javascript; charset=utf-8",
        Some("json") => "application/json",
        Some("glb") => "model/gltf-binary",
        Some("png") => "image/png",
        Some("vert") | Some("frag") | Some("wgsl") | Some("glsl") => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    }
}

/// Serves until the process is stopped; `on_ready` gets the URL once listening.
pub fn serve(
    asset: &Path,
    port: u16,
    viewer: &Path,
    on_ready: &dyn Fn(&str),
) -> anyhow::Result<()> {
    anyhow::ensure!(asset.is_file(), "{}: no such file", asset.display());
    let three = viewer.join("node_modules/three/build/three.module.js");
    anyhow::ensure!(
        three.is_file(),
        "three.js is not installed in {} (run `npm ci --prefix tools/viewer`, which ./scripts/test.sh does)",
        viewer.display()
    );
    let shaders = viewer.join("../../shaders");
    let server = tiny_http::Server::http(("127.0.0.1", port))
        .map_err(|e| anyhow::anyhow!("cannot listen on 127.0.0.1:{port}: {e}"))?;
    let address = server
        .server_addr()
        .to_ip()
        .context("the server has an IP address")?;
    on_ready(&format!("http://127.0.0.1:{}/", address.port()));
    for request in server.incoming_requests() {
        let file = resolve(request.url(), viewer, &shaders, asset);
        let response = match file.and_then(|f| std::fs::read(&f).ok().map(|bytes| (f, bytes))) {
            Some((file, bytes)) => {
                let header = tiny_http::Header::from_bytes("Content-Type", content_type(&file))
                    .expect("static header");
                tiny_http::Response::from_data(bytes)
                    .with_header(header)
                    .boxed()
            }
            None => tiny_http::Response::from_string("not found")
                .with_status_code(404)
                .boxed(),
        };
        // A client that hangs up mid-response is not the server's failure.
        let _ = request.respond(response);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_cannot_leave_their_folders() {
        let (viewer, shaders, asset) = (Path::new("/v"), Path::new("/s"), Path::new("/a.glb"));
        assert_eq!(
            resolve("/", viewer, shaders, asset),
            Some(PathBuf::from("/v/index.html"))
        );
        assert_eq!(
            resolve("/asset.glb?x=1", viewer, shaders, asset),
            Some(PathBuf::from("/a.glb"))
        );
        assert_eq!(
            resolve("/three/build/three.module.js", viewer, shaders, asset),
            Some(PathBuf::from("/v/node_modules/three/build/three.module.js"))
        );
        assert_eq!(
            resolve("/shaders/paintbake.frag", viewer, shaders, asset),
            Some(PathBuf::from("/s/paintbake.frag"))
        );
        assert_eq!(resolve("/../secret", viewer, shaders, asset), None);
        assert_eq!(
            resolve("/shaders/../../etc/passwd", viewer, shaders, asset),
            None
        );
    }
}
