//! From the model's raw rows to boxes: confidence threshold, then class-wise
//! non-maximum suppression.

use serde::Serialize;

/// One detected object, in the pixels of the image it was found in.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Detection {
    /// Class index into the model's names.
    pub class: usize,
    /// Class name.
    pub name: String,
    /// Objectness x class probability.
    pub score: f32,
    /// Left, top, right, bottom, pixels.
    pub bbox: [f32; 4],
}

impl Detection {
    /// Box area, pixels squared.
    pub fn area(&self) -> f32 {
        (self.bbox[2] - self.bbox[0]).max(0.0) * (self.bbox[3] - self.bbox[1]).max(0.0)
    }

    /// Intersection over union with another box.
    pub fn iou(&self, o: &Detection) -> f32 {
        let w = (self.bbox[2].min(o.bbox[2]) - self.bbox[0].max(o.bbox[0])).max(0.0);
        let h = (self.bbox[3].min(o.bbox[3]) - self.bbox[1].max(o.bbox[1])).max(0.0);
        let inter = w * h;
        let union = self.area() + o.area() - inter;
        if union <= 0.0 {
            0.0
        } else {
            inter / union
        }
    }
}

/// Rows `(cx, cy, w, h, objectness, p_0 .. p_{C-1})` to candidate boxes whose best class
/// has confidence at least `min_score`. Rows with a non-finite value are skipped.
pub fn candidates(
    rows: &[f32],
    n_classes: usize,
    min_score: f32,
    names: &[String],
) -> Vec<Detection> {
    let stride = 5 + n_classes;
    let mut out = Vec::new();
    for r in rows.chunks_exact(stride) {
        let obj = r[4];
        if !(obj >= min_score) {
            continue; // cheap reject (also drops NaN): no class can beat its objectness
        }
        let (class, p) =
            r[5..].iter().enumerate().fold(
                (0, f32::MIN),
                |best, (i, &p)| if p > best.1 { (i, p) } else { best },
            );
        let score = obj * p;
        if !(score >= min_score) || !r[..4].iter().all(|x| x.is_finite()) {
            continue;
        }
        let (cx, cy, w, h) = (r[0], r[1], r[2], r[3]);
        out.push(Detection {
            class,
            name: names
                .get(class)
                .cloned()
                .unwrap_or_else(|| format!("class{class}")),
            score,
            bbox: [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0],
        });
    }
    out
}

/// Class-wise non-maximum suppression: highest score first, a box is dropped when it
/// overlaps a kept box of the same class by more than `iou`. Deterministic (ties by
/// position in the input).
pub fn nms(mut cands: Vec<Detection>, iou: f32) -> Vec<Detection> {
    let mut order: Vec<usize> = (0..cands.len()).collect();
    order.sort_by(|&a, &b| cands[b].score.total_cmp(&cands[a].score).then(a.cmp(&b)));
    let mut keep: Vec<usize> = Vec::new();
    for i in order {
        if keep
            .iter()
            .all(|&k| cands[k].class != cands[i].class || cands[k].iou(&cands[i]) <= iou)
        {
            keep.push(i);
        }
    }
    let mut out = Vec::with_capacity(keep.len());
    for k in keep {
        out.push(std::mem::replace(
            &mut cands[k],
            Detection {
                class: 0,
                name: String::new(),
                score: 0.0,
                bbox: [0.0; 4],
            },
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(class: usize, score: f32, bbox: [f32; 4]) -> Detection {
        Detection {
            class,
            name: String::new(),
            score,
            bbox,
        }
    }

    #[test]
    fn nms_keeps_the_best_of_overlapping_boxes_of_one_class_only() {
        let out = nms(
            vec![
                det(0, 0.6, [0.0, 0.0, 10.0, 10.0]),
                det(0, 0.9, [1.0, 1.0, 11.0, 11.0]),
                det(1, 0.5, [0.0, 0.0, 10.0, 10.0]),
                det(0, 0.4, [50.0, 50.0, 60.0, 60.0]),
            ],
            0.45,
        );
        let scores: Vec<f32> = out.iter().map(|d| d.score).collect();
        assert_eq!(scores, [0.9, 0.5, 0.4]);
    }

    #[test]
    fn candidates_use_objectness_times_class_and_skip_nan_rows() {
        let names = vec!["person".to_string(), "car".to_string()];
        let rows = [
            100.0,
            50.0,
            20.0,
            10.0,
            0.9,
            0.1,
            0.8, // car 0.72
            100.0,
            50.0,
            20.0,
            10.0,
            0.5,
            0.3,
            0.2, // 0.15: below
            f32::NAN,
            50.0,
            20.0,
            10.0,
            0.9,
            0.9,
            0.0, // NaN box
            100.0,
            50.0,
            20.0,
            10.0,
            f32::NAN,
            0.9,
            0.0, // NaN objectness
        ];
        let c = candidates(&rows, 2, 0.25, &names);
        assert_eq!(c.len(), 1);
        assert_eq!(c[0].name, "car");
        assert!((c[0].score - 0.72).abs() < 1e-6);
        assert_eq!(c[0].bbox, [90.0, 45.0, 110.0, 55.0]);
    }
}
