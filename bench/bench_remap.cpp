// bench_remap: the integer runtime remap (eigcal_remap_u8) of a 1280x800 grey frame against
// OpenCV's cv::remap with its fixed-point maps (cv::convertMaps to CV_16SC2 + CV_16UC1), on
// the same frame and view: a 100-degree perspective view of a 190-degree stereographic lens.
// eigcal runs two tables: the dense fixed-point one (OpenCV's layout, 6 bytes per pixel) and
// the 16-px mesh with a span mask; OpenCV runs on one thread (cv::setNumThreads(1)), as
// eigcal does. Prints `bench NAME: OURS vs BASELINE THEIRS (RATIO x)` with RATIO = their
// time / ours (above 1: eigcal is faster), then each table's error and the output difference.
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <vector>

#include "eigcal/model.h"
#include "eigcal/remap.h"
#include "eigcal/view.h"

namespace {

const int W = 1280, H = 800;
const int REPS = 41;

double median_ms(std::vector<double> v)
{
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

// The kernels are timed in turn within each repetition (cv, dense, mesh, cv, ...), so that
// a load change on the machine falls on all of them alike; each gets the median of its REPS.
std::vector<double> time_interleaved_ms(const std::vector<std::function<void()>> &fs)
{
    std::vector<std::vector<double>> t(fs.size());
    for (auto &f : fs) f(); // warm up: page in the tables and the frame
    for (int i = 0; i < REPS; i++)
        for (size_t k = 0; k < fs.size(); k++) {
            auto a = std::chrono::steady_clock::now();
            fs[k]();
            auto b = std::chrono::steady_clock::now();
            t[k].push_back(std::chrono::duration<double, std::milli>(b - a).count());
        }
    std::vector<double> med;
    for (auto &v : t) med.push_back(median_ms(v));
    return med;
}

void fill_frame(cv::Mat &m)
{
    // smooth shading, a 40-px checkerboard and fine texture: like a scene, deterministic
    for (int y = 0; y < m.rows; y++)
        for (int x = 0; x < m.cols; x++) {
            int v = (((x / 40) ^ (y / 40)) & 1) ? 170 : 70;
            v += (x + 2 * y) / 64 % 20 + ((x * 5 + y * 3) & 15);
            m.at<uint8_t>(y, x) = (uint8_t)std::min(v, 255);
        }
}

std::string mem(size_t bytes)
{
    char b[32];
    if (bytes >= 1000000) std::snprintf(b, sizeof b, "%.1f MB", bytes / 1e6);
    else std::snprintf(b, sizeof b, "%.1f KB", bytes / 1e3);
    return b;
}

int max_diff(const cv::Mat &a, const cv::Mat &b, const uint8_t *mask_ok)
{
    int d = 0;
    for (int y = 0; y < a.rows; y++)
        for (int x = 0; x < a.cols; x++) {
            if (mask_ok && !mask_ok[(size_t)y * W + x]) continue;
            d = std::max(d, std::abs((int)a.at<uint8_t>(y, x) - (int)b.at<uint8_t>(y, x)));
        }
    return d;
}

// FNV-1a 64 of an image's bytes, so that a change to the kernels shows whether the output moved.
uint64_t fnv(const cv::Mat &m)
{
    uint64_t h = 1469598103934665603ull;
    for (int y = 0; y < m.rows; y++)
        for (int x = 0; x < m.cols; x++) {
            h ^= m.at<uint8_t>(y, x);
            h *= 1099511628211ull;
        }
    return h;
}

int fail(const char *what, int rc)
{
    std::fprintf(stderr, "bench_remap: %s failed: %s\n", what, eigcal_strerror(rc));
    return 1;
}

} // namespace

int main()
{
    struct eigcal_model m;
    struct eigcal_view v;
    struct eigcal_view_bounds b;
    int rc;

    // 190-degree stereographic lens on a 1280x800 sensor: r(95 deg) = 2 f tan(47.5 deg) = 415 px
    rc = eigcal_model_init(&m, EIGCAL_PROJ_STEREOGRAPHIC, eigcal_model_default_f0(W, H), 639.5,
                           399.5, 190.0);
    if (rc) return fail("model", rc);
    if ((rc = eigcal_view_init_perspective(&v, W, H, 100.0))) return fail("view", rc);
    if ((rc = eigcal_view_bounds_init(&b, &m, W, H, 0.0))) return fail("bounds", rc);

    // the dense fixed-point table (OpenCV layout) and the float map OpenCV starts from
    struct eigcal_remap_table dense, flt, mesh, cub;
    eigcal_remap_layout(&dense, EIGCAL_REMAP_OPENCV, W, H, 0);
    eigcal_remap_layout(&flt, EIGCAL_REMAP_FLOAT, W, H, 0);
    eigcal_remap_layout(&mesh, EIGCAL_REMAP_MESH, W, H, 4);
    eigcal_remap_layout(&cub, EIGCAL_REMAP_MESH_CUBIC, W, H, 4);
    std::vector<int16_t> dmap(dense.map_bytes / 2);
    std::vector<uint16_t> dfrac(dense.frac_bytes / 2);
    std::vector<float> fmap(flt.map_bytes / 4);
    std::vector<int32_t> nodes(mesh.map_bytes / 4), cnodes(cub.map_bytes / 4);
    std::vector<uint8_t> mask(EIGCAL_MASK_BYTES(W, H));
    if ((rc = eigcal_remap_build(&dense, &m, &v, &b, dmap.data(), dfrac.data(), NULL)))
        return fail("dense table", rc);
    if ((rc = eigcal_remap_build(&flt, &m, &v, &b, fmap.data(), NULL, NULL)))
        return fail("float table", rc);
    if ((rc = eigcal_remap_build(&mesh, &m, &v, &b, nodes.data(), NULL, mask.data())))
        return fail("mesh table", rc);
    if ((rc = eigcal_remap_build(&cub, &m, &v, &b, cnodes.data(), NULL, NULL)))
        return fail("mesh-cubic table", rc);
    std::vector<uint16_t> spans;
    int k;
    for (k = 1; k <= EIGCAL_MAX_SPAN_RUNS; k++) {
        spans.assign(EIGCAL_SPANS_BYTES(H, k) / 2, 0);
        if (eigcal_remap_build_spans(&mesh, k, spans.data()) == EIGCAL_OK) break;
    }
    if (k > EIGCAL_MAX_SPAN_RUNS) return fail("spans", EIGCAL_EFORMAT);
    std::vector<uint8_t> valid((size_t)W * H);
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) valid[(size_t)y * W + x] = EIGCAL_MASK_GET(mask.data(), W, x, y);
    mesh.mask = NULL; // run on the spans: the small table
    cub.spans = mesh.spans;
    cub.span_runs = mesh.span_runs;
    // the hardware-style meshes, run by the general (per-pixel) path, for reference
    struct eigcal_remap_table ldc, dw;
    eigcal_remap_layout(&ldc, EIGCAL_REMAP_TI_LDC, W, H, 3);
    eigcal_remap_layout(&dw, EIGCAL_REMAP_DW100, W, H, 0);
    std::vector<uint8_t> ldc_map(ldc.map_bytes), dw_map(dw.map_bytes);
    if ((rc = eigcal_remap_build(&ldc, &m, &v, &b, ldc_map.data(), NULL, NULL)))
        return fail("ti-ldc table", rc);
    if ((rc = eigcal_remap_build(&dw, &m, &v, &b, dw_map.data(), NULL, NULL)))
        return fail("dw100 table", rc);
    size_t dense_bytes = dense.map_bytes + dense.frac_bytes;
    size_t mesh_bytes = mesh.map_bytes + EIGCAL_SPANS_BYTES(H, k);

    struct eigcal_remap_error edense, emesh, ecub;
    eigcal_remap_measure(&dense, &m, &v, &b, 1, &edense);
    eigcal_remap_measure(&mesh, &m, &v, &b, 1, &emesh);
    eigcal_remap_measure(&cub, &m, &v, &b, 1, &ecub);

    cv::setNumThreads(1);
    cv::Mat src(H, W, CV_8UC1), out_cv(H, W, CV_8UC1), out_dense(H, W, CV_8UC1),
        out_mesh(H, W, CV_8UC1);
    fill_frame(src);
    cv::Mat fm(H, W, CV_32FC2, fmap.data()), m1, m2;
    cv::convertMaps(fm, cv::noArray(), m1, m2, CV_16SC2);
    size_t cv_bytes = m1.total() * m1.elemSize() + m2.total() * m2.elemSize();

    struct eigcal_image8 s8 = { W, H, 1, W, src.data };
    struct eigcal_image8 dd = { W, H, 1, W, out_dense.data };
    struct eigcal_image8 dm = { W, H, 1, W, out_mesh.data };
    cv::Mat out_other(H, W, CV_8UC1);
    struct eigcal_image8 dx = { W, H, 1, W, out_other.data };
    cv::Mat out_cub(H, W, CV_8UC1);
    struct eigcal_image8 dc = { W, H, 1, W, out_cub.data };
    // The physical floor of each remap: the bytes it must move per frame (read the frame and
    // the table, write the output) timed as memcpy of the same total (a copy of n bytes reads
    // n and writes n), in the same interleaved run.
    const size_t frame = (size_t)W * H;
    const size_t moved_dense = 2 * frame + dense_bytes, moved_mesh = 2 * frame + mesh_bytes;
    std::vector<uint8_t> cp_from(moved_dense / 2 + 64, 1), cp_to(moved_dense / 2 + 64);
    const std::vector<double> t = time_interleaved_ms({
        [&] { cv::remap(src, out_cv, m1, m2, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0)); },
        [&] { if (eigcal_remap_u8(&dense, &s8, &dd, 0, 0, EIGCAL_PLANE_FULL, 0)) std::abort(); },
        [&] { if (eigcal_remap_u8(&mesh, &s8, &dm, 0, 0, EIGCAL_PLANE_FULL, 0)) std::abort(); },
        [&] { if (eigcal_remap_u8(&ldc, &s8, &dx, 0, 0, EIGCAL_PLANE_FULL, 0)) std::abort(); },
        [&] { if (eigcal_remap_u8(&dw, &s8, &dx, 0, 0, EIGCAL_PLANE_FULL, 0)) std::abort(); },
        [&] { if (eigcal_remap_u8(&cub, &s8, &dc, 0, 0, EIGCAL_PLANE_FULL, 0)) std::abort(); },
        [&] { std::memcpy(cp_to.data(), cp_from.data(), moved_dense / 2); },
        [&] { std::memcpy(cp_to.data(), cp_from.data(), moved_mesh / 2); },
    });
    const double f_dense = t[6], f_mesh = t[7];
    const double t_cv = t[0], t_dense = t[1], t_mesh = t[2], t_ldc = t[3], t_dw = t[4],
                 t_cub = t[5];

    // OpenCV's kernel on eigcal's own dense table (it takes the layout as it is): the two
    // integer kernels should agree within 1 level; convertMaps rounds the float map to
    // 1/32 px by itself, which can move a sharp edge by a few levels
    cv::Mat e1(H, W, CV_16SC2, dmap.data()), e2(H, W, CV_16UC1, dfrac.data()), out_cv_same;
    cv::remap(src, out_cv_same, e1, e2, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));

    std::printf("bench remap-dense %dx%d: %.2f ms/frame (%s table) vs cv::remap %.2f ms/frame "
                "(%s maps) (%.2fx); floor %.2f ms (%s moved, memcpy)\n", W, H, t_dense,
                mem(dense_bytes).c_str(), t_cv, mem(cv_bytes).c_str(), t_cv / t_dense, f_dense,
                mem(moved_dense).c_str());
    std::printf("bench remap-mesh %dx%d: %.2f ms/frame (%s table) vs cv::remap %.2f ms/frame "
                "(%s maps) (%.2fx); floor %.2f ms (%s moved, memcpy)\n", W, H, t_mesh,
                mem(mesh_bytes).c_str(), t_cv, mem(cv_bytes).c_str(), t_cv / t_mesh, f_mesh,
                mem(moved_mesh).c_str());
    std::printf("bench remap-mesh-cubic %dx%d: %.2f ms/frame (%s table) vs cv::remap %.2f ms/frame "
                "(%s maps) (%.2fx); floor %.2f ms (%s moved, memcpy)\n", W, H, t_cub,
                mem(mesh_bytes).c_str(), t_cv, mem(cv_bytes).c_str(), t_cv / t_cub, f_mesh,
                mem(moved_mesh).c_str());
    std::printf("  output fnv1a64: dense %016llx, mesh %016llx, mesh-cubic %016llx\n",
                (unsigned long long)fnv(out_dense), (unsigned long long)fnv(out_mesh),
                (unsigned long long)fnv(out_cub));
    std::printf("  one thread each (cv::setNumThreads(1)), median of %d frames, timed in turn; 190-deg "
                "stereographic lens, 100-deg front view\n", REPS);
    std::printf("  dense: error vs exact map max %.4f px, RMS %.4f px; output vs cv::remap: "
                "max %d grey levels (%d with cv::remap on eigcal's own table)\n", edense.max_px,
                edense.rms_px, max_diff(out_dense, out_cv, NULL),
                max_diff(out_dense, out_cv_same, NULL));
    std::printf("  mesh (16 px, spans k=%d): error vs exact map max %.4f px, RMS %.4f px; "
                "table %.0fx smaller than OpenCV's maps; output vs cv::remap: max %d grey "
                "levels (valid pixels)\n", k, emesh.max_px, emesh.rms_px,
                (double)cv_bytes / (double)mesh_bytes, max_diff(out_mesh, out_cv, valid.data()));
    std::printf("  mesh-cubic (16 px, same nodes and spans): error vs exact map max %.4f px, RMS "
                "%.4f px; output vs cv::remap: max %d grey levels (valid pixels)\n", ecub.max_px,
                ecub.rms_px, max_diff(out_cub, out_cv, valid.data()));
    std::printf("  general path (per pixel, no spans): ti-ldc m=3 %.2f ms/frame (%s), dw100 %.2f "
                "ms/frame (%s)\n", t_ldc, mem(ldc.map_bytes).c_str(), t_dw, mem(dw.map_bytes).c_str());
    std::printf("  aim (mesh as fast as OpenCV, table >= 64x smaller, error <= 0.1 px): speed "
                "%s, size %s, error %s; mesh-cubic: speed %s, size %s, error %s\n",
                t_mesh <= t_cv ? "met" : "NOT met", cv_bytes >= 64 * mesh_bytes ? "met" : "NOT met",
                emesh.max_px <= 0.1 ? "met" : "NOT met", t_cub <= t_cv ? "met" : "NOT met",
                cv_bytes >= 64 * mesh_bytes ? "met" : "NOT met", ecub.max_px <= 0.1 ? "met" : "NOT met");
    return 0;
}
