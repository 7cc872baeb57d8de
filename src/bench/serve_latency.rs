//! `regolith bench --serve`: request latency of `regolith serve` (p50, p99 over the requests,
//! the client's wall time from connect to the last byte of the `.npz`), at each `--serve-sizes`
//! size, for the preview tier (`render.quality = "preview"`) and for path tracing at the
//! sample count that reaches 1 % relative RMS noise; and the preview tier's error against the
//! path tracer at the same pose.
//!
//! The scene: the `--error-model` (default plain Bennu, no procedural family) under the
//! scenario's default camera and photometry, the poses the scenario's default orbit gives.
//! Noise (path tracing): two renders of one pose with independent seeds, `sqrt(mean((a -
//! b)^2) / 2) / mean`, over the body interior (mask eroded by 2 px); the sample count is the
//! first power of two from 1 whose noise is at most 1 %. Preview error: relative RMS of the
//! preview's radiance against a 256-spp path-traced reference (its own noise left in, and
//! stated), and the bias, mean(preview) / mean(reference) - 1 (the light the bounces carry).

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Instant;

use super::BenchArgs;
use crate::error::{Error, Result};
use crate::render::{self, RenderSettings, Stream};
use crate::scenario::Resolved;
use crate::scenario::layers::{Override, resolve};
use crate::sequence::{self, Prepared};
use crate::serve::{RenderServer, ServeOptions};

/// Pixels of the body mask this close to its border are not scored.
const ERODE_PX: i64 = 2;
/// The path tracer's noise target (relative RMS).
const NOISE_TARGET: f64 = 0.01;
/// Reference samples for the preview's error.
const REFERENCE_SPP: u32 = 256;

fn scenario(args: &BenchArgs, size: u32, quality: &str, spp: u32) -> Result<Resolved> {
    let model = args.models.join(&args.error_model);
    let mut o = vec![
        Override::option("bench", "model.file", toml::Value::String(model.display().to_string())),
        Override::option("bench", "body.family", toml::Value::String("none".into())),
        Override::option("bench", "camera.width", toml::Value::Integer(size.into())),
        Override::option("bench", "camera.height", toml::Value::Integer(size.into())),
        Override::option("bench", "render.quality", toml::Value::String(quality.into())),
        Override::option("bench", "render.spp", toml::Value::Integer(spp.into())),
        Override::option("bench", "trajectory.frames", toml::Value::Integer(64)),
    ];
    for s in &args.set {
        o.push(Override::parse_set(s)?);
    }
    resolve(None, &o)
}

/// The body interior: mask pixels at least ERODE_PX from any sky pixel.
fn interior(mask: &[u8], w: u32, h: u32) -> Vec<usize> {
    let (w, h) = (w as i64, h as i64);
    let body = |x: i64, y: i64| x >= 0 && y >= 0 && x < w && y < h && mask[(y * w + x) as usize] != 0;
    (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .filter(|&(x, y)| (-ERODE_PX..=ERODE_PX).all(|dy| (-ERODE_PX..=ERODE_PX).all(|dx| body(x + dx, y + dy))))
        .map(|(x, y)| (y * w + x) as usize)
        .collect()
}

/// Film radiance of row 0 at `spp`, `max_bounces` and `seed`, and its mask.
fn film(p: &Prepared, spp: u32, max_bounces: u32, seed: u64) -> (Vec<f32>, Vec<u8>) {
    let view = sequence::view(p, 0);
    let settings = RenderSettings { spp, max_bounces, seed, ..p.settings };
    let f = render::render_frame(&p.scene, &view, &settings, Stream::Image, true, &|_| {});
    (f.radiance, f.mask)
}

fn mean_over(v: &[f32], at: &[usize]) -> f64 {
    at.iter().map(|&i| v[i] as f64).sum::<f64>() / at.len().max(1) as f64
}

/// Relative RMS noise of `p`'s path tracer at `spp` (two independent seeds).
fn noise(p: &Prepared, spp: u32) -> f64 {
    let (a, mask) = film(p, spp, p.settings.max_bounces, 1);
    let (b, _) = film(p, spp, p.settings.max_bounces, 2);
    let k = &p.intrinsics;
    let at = interior(&mask, k.width, k.height);
    let mse = at.iter().map(|&i| (a[i] as f64 - b[i] as f64).powi(2)).sum::<f64>() / at.len().max(1) as f64;
    (mse / 2.0).sqrt() / (0.5 * (mean_over(&a, &at) + mean_over(&b, &at)))
}

/// p-th percentile (nearest rank) of sorted values.
fn percentile(sorted: &[f64], p: f64) -> f64 {
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// One request over a fresh connection; the reply's status and length.
fn request(addr: &str, body: &str) -> std::io::Result<(u16, usize)> {
    let mut s = TcpStream::connect(addr)?;
    write!(
        s,
        "POST /render HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    )?;
    let mut reply = Vec::new();
    s.read_to_end(&mut reply)?;
    let status = reply.get(9..12).and_then(|c| std::str::from_utf8(c).ok()?.parse().ok()).unwrap_or(0);
    Ok((status, reply.len()))
}

/// Latencies (s, sorted) of `n` requests to a server of `resolved`, poses from its trajectory.
fn latencies(resolved: &Resolved, threads: usize, n: usize) -> Result<Vec<f64>> {
    let opts = ServeOptions { listen: "127.0.0.1:0".into(), threads: Some(threads), queue: 4 };
    let server = RenderServer::bind(resolved, &opts)?;
    let addr = server.addr();
    let bodies: Vec<String> = (0..n)
        .map(|i| {
            let rows = &server.simulator().prepared.trajectory.rows;
            let r = &rows[i % rows.len()];
            let (c, s) = (r.cam_w_km, r.sun_w_km);
            format!(
                r#"{{"cam_km": [{}, {}, {}], "sun_km": [{}, {}, {}], "frame": {i}, "outputs": ["image", "depth"]}}"#,
                c.x, c.y, c.z, s.x, s.y, s.z
            )
        })
        .collect();
    // The server runs until the process ends.
    std::thread::spawn(move || server.serve());
    let mut times = Vec::with_capacity(n);
    for body in &bodies {
        let t = Instant::now();
        let (status, _) = request(&addr, body).map_err(|e| Error::other(format!("bench --serve: {e}")))?;
        if status != 200 {
            return Err(Error::other(format!("bench --serve: the server answered {status}")));
        }
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    Ok(times)
}

pub fn run(args: &BenchArgs) -> Result<()> {
    let threads = args.threads.unwrap_or_else(rayon::current_num_threads);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::other(format!("cannot start {threads} threads: {e}")))?;
    println!(
        "regolith {} bench --serve: {} (no family), {} thread(s), {} requests per tier, one connection each, outputs image and depth",
        env!("CARGO_PKG_VERSION"),
        args.error_model,
        threads,
        args.serve_requests
    );
    for &size in &args.serve_sizes {
        // The path tracer's sample count for 1 % noise, and the preview's error at that pose.
        let full = pool.install(|| sequence::prepare(&scenario(args, size, "full", 1)?))?;
        let mut spp = 1;
        let mut n = pool.install(|| noise(&full, spp));
        while n > NOISE_TARGET && spp < 4096 {
            spp *= 2;
            n = pool.install(|| noise(&full, spp));
        }
        let (reference, mask) = pool.install(|| film(&full, REFERENCE_SPP, full.settings.max_bounces, 3));
        let (preview, _) = pool.install(|| film(&full, 1, 0, 1));
        let at = interior(&mask, size, size);
        let ref_mean = mean_over(&reference, &at);
        let rms = (at.iter().map(|&i| (preview[i] as f64 - reference[i] as f64).powi(2)).sum::<f64>()
            / at.len().max(1) as f64)
            .sqrt()
            / ref_mean;
        let bias = mean_over(&preview, &at) / ref_mean - 1.0;
        let ref_noise = pool.install(|| noise(&full, REFERENCE_SPP));
        println!(
            "  {size} x {size} px: path tracing reaches {:.2} % noise at {spp} spp; preview vs {REFERENCE_SPP}-spp path tracing (its noise {:.2} %): relative RMS {:.2} %, bias {:+.2} % ({} interior px)",
            100.0 * n,
            100.0 * ref_noise,
            100.0 * rms,
            100.0 * bias,
            at.len()
        );
        for (tier, quality, tier_spp) in [("preview", "preview", 1), ("path", "full", spp)] {
            let t = latencies(&scenario(args, size, quality, tier_spp)?, threads, args.serve_requests)?;
            let mean = t.iter().sum::<f64>() / t.len() as f64;
            println!(
                "    {tier:>7} ({tier_spp} spp): p50 {:.3} s, p99 {:.3} s, mean {:.3} s ({:.1} frames/s)",
                percentile(&t, 50.0),
                percentile(&t, 99.0),
                mean,
                1.0 / mean
            );
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 50.0), 50.0);
        assert_eq!(percentile(&v, 99.0), 99.0);
        assert_eq!(percentile(&[3.0], 99.0), 3.0);
    }

    #[test]
    fn interior_erodes_the_mask_by_two_pixels() {
        let mut mask = vec![0u8; 100];
        for y in 1..9 {
            for x in 1..9 {
                mask[y * 10 + x] = 1;
            }
        }
        let at = interior(&mask, 10, 10);
        assert_eq!(at.len(), 16); // 3..=6 in x and y
        assert!(at.contains(&33) && at.contains(&66) && !at.contains(&22));
    }
}
