// A plain compiled A* to measure the toolkit's numba A* against (benchmarks only; built by
// benchmarks/bench_astar.py with g++ -O3, never by the tests).
//
// Same problem as the toolkit's kernel on a raw grid (paper protocol, no inflation):
// 8-connected (2D) or 26-connected (3D) moves between free cells, corner cutting allowed,
// step length sqrt((dx res)^2 + (dy res)^2 + (z2 - z1)^2), octile heuristic (exact free-space
// lattice cost, admissible), binary heap (std::priority_queue of (f, node)), lazy deletion.
// Like any decent implementation it pads the grid by one blocked cell (no bounds checks) and
// marks visited nodes with a per-query generation number instead of clearing arrays.
//
// Input (binary, little endian): int64 nl, ny, nx, three_d, nq, repeats; double res;
// double levels[nl]; uint8 blocked[nl*ny*nx]; int64 queries[nq][2] (flat unpadded
// (L*ny+iy)*nx+ix). Output (text): one line per query "cost expansions median_seconds"
// (thread CPU time, like the Python side's time.thread_time()).
#include <algorithm>
#include <cmath>
#include <ctime>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <limits>
#include <queue>
#include <utility>
#include <vector>

static double octile(int ax, int ay, int az, double az_m, double res, double dzmin) {
  // exact obstacle-free lattice cost (same decomposition as the toolkit's kernel)
  int lo = std::min(ax, ay), hi = std::max(ax, ay);
  double c_diag = res * std::sqrt(2.0);
  if (az == 0) return (hi - lo) * res + lo * c_diag;
  double c_hv = std::sqrt(res * res + dzmin * dzmin);
  double c_3 = std::sqrt(2.0 * res * res + dzmin * dzmin);
  int c = az;
  if (c <= lo) return c * c_3 + (lo - c) * c_diag + (hi - lo) * res;
  if (c <= hi) return lo * c_3 + (c - lo) * c_hv + (hi - c) * res;
  return lo * c_3 + (hi - lo) * c_hv + (c - hi) * dzmin;
  (void)az_m;
}

int main(int argc, char** argv) {
  if (argc != 2) { std::fprintf(stderr, "usage: astar_ref INPUT\n"); return 2; }
  std::FILE* f = std::fopen(argv[1], "rb");
  if (!f) { std::perror(argv[1]); return 2; }
  int64_t hdr[6];
  double res;
  if (std::fread(hdr, 8, 6, f) != 6 || std::fread(&res, 8, 1, f) != 1) return 2;
  const int64_t nl = hdr[0], ny = hdr[1], nx = hdr[2], nq = hdr[4], repeats = hdr[5];
  const bool three_d = hdr[3] != 0;
  std::vector<double> levels(nl);
  std::vector<uint8_t> raw(nl * ny * nx);
  std::vector<int64_t> q(2 * nq);
  if (std::fread(levels.data(), 8, nl, f) != (size_t)nl) return 2;
  if (std::fread(raw.data(), 1, raw.size(), f) != raw.size()) return 2;
  if (std::fread(q.data(), 8, q.size(), f) != q.size()) return 2;
  std::fclose(f);

  const int64_t nlp = nl + 2, nyp = ny + 2, nxp = nx + 2, nxy = nyp * nxp, n = nlp * nxy;
  std::vector<uint8_t> blocked(n, 1);
  for (int64_t L = 0; L < nl; ++L)
    for (int64_t y = 0; y < ny; ++y)
      for (int64_t x = 0; x < nx; ++x)
        blocked[((L + 1) * nyp + y + 1) * nxp + x + 1] = raw[(L * ny + y) * nx + x];
  std::vector<double> lvp(nlp);
  for (int64_t L = 0; L < nlp; ++L) lvp[L] = levels[std::min(std::max<int64_t>(L - 1, 0), nl - 1)];
  double dzmin = std::numeric_limits<double>::infinity();
  for (int64_t L = 0; L + 1 < nl; ++L) dzmin = std::min(dzmin, levels[L + 1] - levels[L]);
  if (!std::isfinite(dzmin)) dzmin = 1.0;

  struct Move { int dz, dy, dx; int64_t delta; double h; };
  std::vector<Move> moves;
  for (int dz = -1; dz <= 1; ++dz) {
    if (!three_d && dz) continue;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        if (!dz && !dy && !dx) continue;
        moves.push_back({dz, dy, dx, (dz * nyp + dy) * nxp + dx, res * std::sqrt(double(dx * dx + dy * dy))});
      }
  }
  // step length of every move from every level (levels may be unevenly spaced)
  const size_t nm = moves.size();
  std::vector<double> steps(nlp * nm);
  for (int64_t L = 0; L < nlp; ++L)
    for (size_t m = 0; m < nm; ++m) {
      const int64_t L2 = std::min(std::max<int64_t>(L + moves[m].dz, 0), nlp - 1);
      const double vz = lvp[L2] - lvp[L];
      steps[L * nm + m] = std::sqrt(moves[m].h * moves[m].h + vz * vz);
    }
  std::vector<double> g(n);
  std::vector<int32_t> parent(n);
  std::vector<uint32_t> seen(n, 0), closed(n, 0);
  uint32_t gen = 0;
  using Entry = std::pair<double, int64_t>;

  for (int64_t k = 0; k < nq; ++k) {
    auto pad = [&](int64_t flat) {
      int64_t L = flat / (ny * nx), r = flat % (ny * nx);
      return ((L + 1) * nyp + r / nx + 1) * nxp + r % nx + 1;
    };
    const int64_t s = pad(q[2 * k]), t = pad(q[2 * k + 1]);
    const int64_t tL = t / nxy, ty = (t % nxy) / nxp, tx = t % nxp;
    std::vector<double> times;
    double cost = 0;
    int64_t exps = 0;
    for (int64_t rep = 0; rep < repeats; ++rep) {
      // CPU time of this thread: what a shared, loaded machine disturbs least
      timespec ts0, ts1;
      clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts0);
      ++gen;
      std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> open;
      auto heur = [&](int64_t m) {
        int64_t L = m / nxy, y = (m % nxy) / nxp, x = m % nxp;
        return octile(int(std::llabs(x - tx)), int(std::llabs(y - ty)), int(std::llabs(L - tL)),
                      std::fabs(lvp[L] - lvp[tL]), res, dzmin);
      };
      g[s] = 0.0; seen[s] = gen; parent[s] = -1;
      open.push({heur(s), s});
      cost = std::numeric_limits<double>::infinity();
      exps = 0;
      while (!open.empty()) {
        auto [fv, u] = open.top();
        open.pop();
        if (closed[u] == gen) continue;
        closed[u] = gen;
        ++exps;
        if (u == t) { cost = g[u]; break; }
        const int64_t L = u / nxy;
        const double gu = g[u];
        const double* st = &steps[L * nm];
        for (size_t m = 0; m < nm; ++m) {
          const int64_t v = u + moves[m].delta;
          if (blocked[v] || closed[v] == gen) continue;
          const double g2 = gu + st[m];
          if (seen[v] == gen && g2 >= g[v]) continue;
          g[v] = g2; seen[v] = gen; parent[v] = int32_t(u);
          open.push({g2 + heur(v), v});
        }
        (void)fv;
      }
      clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts1);
      times.push_back(double(ts1.tv_sec - ts0.tv_sec) + 1e-9 * double(ts1.tv_nsec - ts0.tv_nsec));
    }
    std::sort(times.begin(), times.end());
    std::printf("%.12f %lld %.9f\n", cost, (long long)exps, times[times.size() / 2]);
  }
  return 0;
}
