//! Pictures: the project's SVG plots rendered to PNG, for viewers and documents that
//! take no SVG, and for tests that check a picture shows something.
#![deny(missing_docs)]

use resvg::{tiny_skia, usvg};
use std::path::Path;
use std::sync::{Arc, OnceLock};

/// What can go wrong rendering a picture.
#[derive(Debug, thiserror::Error)]
pub enum PictureError {
    /// The SVG does not parse.
    #[error("not an SVG picture: {0}")]
    Svg(String),
    /// Its size is zero or too large to render.
    #[error("cannot render a {width} x {height} picture")]
    Size {
        /// Width, px.
        width: f32,
        /// Height, px.
        height: f32,
    },
    /// The PNG could not be encoded.
    #[error("cannot encode PNG: {0}")]
    Png(String),
    /// A file could not be written.
    #[error("writing {path}: {why}")]
    Write {
        /// The file.
        path: String,
        /// Why.
        why: std::io::Error,
    },
}

/// A rendered picture: RGBA pixels, premultiplied, row by row.
pub struct Raster {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    pixmap: tiny_skia::Pixmap,
}

impl Raster {
    /// The share of pixels that differ from the picture's corner pixel (its background):
    /// how much of it is drawn.
    pub fn drawn_share(&self) -> f64 {
        let px = self.pixmap.pixels();
        let bg = px[0];
        px.iter().filter(|p| **p != bg).count() as f64 / px.len() as f64
    }

    /// The picture as PNG.
    pub fn png(&self) -> Result<Vec<u8>, PictureError> {
        self.pixmap
            .encode_png()
            .map_err(|e| PictureError::Png(e.to_string()))
    }
}

/// The machine's fonts, loaded once (a few hundred files are scanned). The generic
/// families the pictures name map to DejaVu, Debian's default, where it is installed.
fn fonts() -> Arc<usvg::fontdb::Database> {
    static FONTS: OnceLock<Arc<usvg::fontdb::Database>> = OnceLock::new();
    FONTS
        .get_or_init(|| {
            let mut db = usvg::fontdb::Database::new();
            db.load_system_fonts();
            let has = |db: &usvg::fontdb::Database, family: &str| {
                db.faces()
                    .any(|f| f.families.iter().any(|(n, _)| n == family))
            };
            if has(&db, "DejaVu Sans") {
                db.set_sans_serif_family("DejaVu Sans");
            }
            if has(&db, "DejaVu Sans Mono") {
                db.set_monospace_family("DejaVu Sans Mono");
            }
            if has(&db, "DejaVu Serif") {
                db.set_serif_family("DejaVu Serif");
            }
            Arc::new(db)
        })
        .clone()
}

/// Renders `svg` at its own size.
pub fn render(svg: &str) -> Result<Raster, PictureError> {
    let opt = usvg::Options {
        fontdb: fonts(),
        ..usvg::Options::default()
    };
    let tree = usvg::Tree::from_str(svg, &opt).map_err(|e| PictureError::Svg(e.to_string()))?;
    let size = tree.size().to_int_size();
    let (width, height) = (size.width(), size.height());
    let mut pixmap = tiny_skia::Pixmap::new(width, height).ok_or(PictureError::Size {
        width: tree.size().width(),
        height: tree.size().height(),
    })?;
    resvg::render(&tree, tiny_skia::Transform::default(), &mut pixmap.as_mut());
    Ok(Raster {
        width,
        height,
        pixmap,
    })
}

/// Writes `svg` to `path` (an `.svg` file) and its rendering beside it, the same name
/// with `.png`.
pub fn write_svg_and_png(path: &Path, svg: &str) -> Result<(), PictureError> {
    let write = |p: &Path, bytes: &[u8]| {
        std::fs::write(p, bytes).map_err(|why| PictureError::Write {
            path: p.display().to_string(),
            why,
        })
    };
    write(path, svg.as_bytes())?;
    write(&path.with_extension("png"), &render(svg)?.png()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_picture_with_text_and_shapes_is_drawn_at_its_size() {
        let svg = r#"<svg xmlns="http://www.w3.org/2000/svg" width="200" height="80" font-family="sans-serif"><rect width="100%" height="100%" fill="white"/><text x="10" y="40" font-size="20">leaseway</text></svg>"#;
        let r = render(svg).unwrap();
        assert_eq!((r.width, r.height), (200, 80));
        // The text alone is drawn: without a font it would be blank.
        let share = r.drawn_share();
        assert!(share > 0.01 && share < 0.5, "{share}");
        let png = r.png().unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }

    #[test]
    fn what_is_not_an_svg_is_an_error_not_a_panic() {
        assert!(matches!(render("<html/>"), Err(PictureError::Svg(_))));
        assert!(matches!(render("junk"), Err(PictureError::Svg(_))));
        let empty = r#"<svg xmlns="http://www.w3.org/2000/svg" width="0" height="10"/>"#;
        assert!(render(empty).is_err());
    }
}
