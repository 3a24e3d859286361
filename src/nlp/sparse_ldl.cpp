#include "stride/nlp/sparse_ldl.hpp"

#include <suitesparse/cholmod.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace stride::nlp {

namespace {
constexpr int kPanel = 32;  // columns factored one by one before a blocked update
constexpr int kNarrow = 8;  // supernodes at most this wide take the plain loops
using Matrix = Eigen::Map<Eigen::MatrixXd, 0, Eigen::OuterStride<>>;
using ConstMatrix = Eigen::Map<const Eigen::MatrixXd, 0, Eigen::OuterStride<>>;
}  // namespace

struct SparseLdl::Impl {
  int n = 0, nz = 0;
  std::vector<int> rows, cols;  // the pattern as given (for same_pattern)
  // Supernodes (from CHOLMOD's symbolic analysis): supernode s holds the columns
  // super[s] .. super[s+1]-1 of the permuted matrix and the rows index[pi[s] .. pi[s+1]-1]
  // (its own columns first, then ascending), its values column-major from x[px[s]].
  int nsuper = 0;
  std::vector<int> super, pi, px, index, perm;  // perm[k]: the original row of permuted row k
  std::vector<int> col_super;                   // permuted column -> its supernode
  std::vector<int> entry;                       // pattern pair -> position in x
  std::vector<double> x, d;                     // L (unit diagonal implied) and D
  std::vector<double> update, scaled;           // dense scratch: one supernode's update
  std::vector<int> relative;                    // rows of a supernode's update within its target
  mutable std::vector<double> work, gathered;   // solve: the permuted right-hand side, a gather
  int negative = 0, floored = 0;
  double flops = 0.0;

  double floor_ = 0.0;

  void factor(const double* values, double floor);
  void factor_narrow(int s);
  void factor_wide(int s);
  template <class F>
  void for_each_target_column(int s, F&& f);
  double pivot(double value, int column);  // floored and counted; stored in d
  void solve(double* rhs) const;
};

SparseLdl::SparseLdl(int n, int nz, const int* rows, const int* cols, bool one_based,
                     Ordering ordering)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  if (n <= 0 || nz < 0) {
    throw std::invalid_argument("sparse_ldl: a matrix of dimension " + std::to_string(n) +
                                " with " + std::to_string(nz) + " entries; allowed: n > 0, nz >= 0");
  }
  m.n = n;
  m.nz = nz;
  m.rows.assign(rows, rows + nz);
  m.cols.assign(cols, cols + nz);
  const int base = one_based ? 1 : 0;
  // The lower triangle's pattern, column by column, every diagonal entry present.
  std::vector<std::vector<int>> lower(n);
  for (int k = 0; k < nz; ++k) {
    int r = rows[k] - base, c = cols[k] - base;
    if (r < 0 || r >= n || c < 0 || c >= n) {
      throw std::invalid_argument("sparse_ldl: entry " + std::to_string(k) + " at (" +
                                  std::to_string(rows[k]) + ", " + std::to_string(cols[k]) +
                                  ") outside a matrix of dimension " + std::to_string(n) +
                                  (one_based ? " (indices from 1)" : " (indices from 0)"));
    }
    if (r < c) std::swap(r, c);
    lower[c].push_back(r);
  }
  size_t total = 0;
  for (int j = 0; j < n; ++j) {
    lower[j].push_back(j);
    std::sort(lower[j].begin(), lower[j].end());
    lower[j].erase(std::unique(lower[j].begin(), lower[j].end()), lower[j].end());
    total += lower[j].size();
  }

  cholmod_common common;
  cholmod_start(&common);
  common.print = 0;
  common.error_handler = nullptr;
  common.supernodal = CHOLMOD_SUPERNODAL;
  common.nmethods = 1;
  common.method[0].ordering = ordering == Ordering::kAmd ? CHOLMOD_AMD : CHOLMOD_NESDIS;
  common.postorder = 1;
  cholmod_sparse* a = cholmod_allocate_sparse(n, n, total, 1, 1, -1, CHOLMOD_PATTERN, &common);
  cholmod_factor* l = nullptr;
  if (a) {
    int* ap = static_cast<int*>(a->p);
    int* ai = static_cast<int*>(a->i);
    int p = 0;
    for (int j = 0; j < n; ++j) {
      ap[j] = p;
      for (int r : lower[j]) ai[p++] = r;
    }
    ap[n] = p;
    l = cholmod_analyze(a, &common);
  }
  if (!l || !l->is_super) {
    const int status = common.status;
    cholmod_free_factor(&l, &common);
    cholmod_free_sparse(&a, &common);
    cholmod_finish(&common);
    throw std::runtime_error("sparse_ldl: CHOLMOD's analysis failed (status " + std::to_string(status) + ")");
  }
  m.nsuper = static_cast<int>(l->nsuper);
  const int* lsuper = static_cast<const int*>(l->super);
  const int* lpi = static_cast<const int*>(l->pi);
  const int* lpx = static_cast<const int*>(l->px);
  const int* ls = static_cast<const int*>(l->s);
  const int* lperm = static_cast<const int*>(l->Perm);
  m.super.assign(lsuper, lsuper + m.nsuper + 1);
  m.pi.assign(lpi, lpi + m.nsuper + 1);
  m.px.assign(lpx, lpx + m.nsuper + 1);
  m.index.assign(ls, ls + m.pi[m.nsuper]);
  m.perm.assign(lperm, lperm + n);
  m.flops = common.fl;
  const size_t xsize = l->xsize;
  cholmod_free_factor(&l, &common);
  cholmod_free_sparse(&a, &common);
  cholmod_finish(&common);

  std::vector<int> inverse(n);
  for (int k = 0; k < n; ++k) inverse[m.perm[k]] = k;
  m.col_super.resize(n);
  size_t largest_update = 0;
  int widest = 0;
  for (int s = 0; s < m.nsuper; ++s) {
    for (int j = m.super[s]; j < m.super[s + 1]; ++j) m.col_super[j] = s;
    const int nscol = m.super[s + 1] - m.super[s];
    const size_t below = static_cast<size_t>(m.pi[s + 1] - m.pi[s] - nscol);
    largest_update = std::max(largest_update, below * below);  // (a narrow one uses below)
    widest = std::max({widest, static_cast<int>(below) * nscol, nscol * kPanel});
  }
  m.entry.resize(nz);
  for (int k = 0; k < nz; ++k) {
    int r = inverse[rows[k] - base], c = inverse[cols[k] - base];
    if (r < c) std::swap(r, c);
    const int s = m.col_super[c];
    const int* first = m.index.data() + m.pi[s];
    const int* last = m.index.data() + m.pi[s + 1];
    const int* at = std::lower_bound(first + (c - m.super[s]), last, r);
    if (at == last || *at != r) throw std::logic_error("sparse_ldl: an entry outside the symbolic pattern");
    const int nsrow = m.pi[s + 1] - m.pi[s];
    m.entry[k] = m.px[s] + (c - m.super[s]) * nsrow + static_cast<int>(at - first);
  }
  m.x.assign(xsize, 0.0);
  m.d.assign(n, 0.0);
  m.update.assign(std::max<size_t>(largest_update, 1), 0.0);
  m.scaled.assign(std::max(widest, 1), 0.0);
  m.relative.assign(n, 0);
  m.work.assign(n, 0.0);
  m.gathered.assign(n, 0.0);
}

SparseLdl::~SparseLdl() = default;

int SparseLdl::dimension() const { return impl_->n; }
int SparseLdl::nonzeros() const { return impl_->nz; }
bool SparseLdl::same_pattern(int n, int nz, const int* rows, const int* cols) const {
  const Impl& m = *impl_;
  return n == m.n && nz == m.nz && std::equal(rows, rows + nz, m.rows.begin()) &&
         std::equal(cols, cols + nz, m.cols.begin());
}
void SparseLdl::factor(const double* values, double pivot_floor) {
  if (!(pivot_floor > 0.0) || !std::isfinite(pivot_floor)) {
    throw std::invalid_argument("sparse_ldl: pivot floor " + std::to_string(pivot_floor) + "; allowed: a finite number > 0");
  }
  impl_->factor(values, pivot_floor);
}
int SparseLdl::negative_pivots() const { return impl_->negative; }
int SparseLdl::floored_pivots() const { return impl_->floored; }
void SparseLdl::solve(double* rhs) const { impl_->solve(rhs); }
double SparseLdl::factor_nonzeros() const { return static_cast<double>(impl_->x.size()); }
double SparseLdl::flops() const { return impl_->flops; }

// Right-looking: each supernode is factored once every update from its descendants has been
// subtracted from it, then sends its own update L21 D L21^T to the supernodes its rows belong to.
double SparseLdl::Impl::pivot(double value, int column) {
  if (!(std::abs(value) >= floor_)) {  // also a NaN
    value = value < 0.0 ? -floor_ : floor_;
    ++floored;
  }
  if (value < 0.0) ++negative;
  d[column] = value;
  return value;
}

void SparseLdl::Impl::factor(const double* values, double floor) {
  std::fill(x.begin(), x.end(), 0.0);
  for (int k = 0; k < nz; ++k) x[entry[k]] += values[k];
  negative = 0;
  floored = 0;
  floor_ = floor;
  for (int s = 0; s < nsuper; ++s) {
    const int nscol = super[s + 1] - super[s];
    if (nscol <= kNarrow) {
      factor_narrow(s);
    } else {
      factor_wide(s);
    }
  }
}

// Calls f(jj, column) for each row jj of supernode s's rows below its diagonal block, with the
// ancestor's column that row is (row jj of the update is column jj of it, which belongs to one
// ancestor), after setting relative[jj..] to where the rows jj.. sit in that ancestor (its rows
// include them; both ascending).
template <class F>
void SparseLdl::Impl::for_each_target_column(int s, F&& f) {
  const int nscol = super[s + 1] - super[s];
  const int below = pi[s + 1] - pi[s] - nscol;
  const int* rows_below = index.data() + pi[s] + nscol;
  for (int i = 0; i < below;) {
    const int t = col_super[rows_below[i]];
    const int t_rows = pi[t + 1] - pi[t];
    const int* t_index = index.data() + pi[t];
    for (int ii = i, q = rows_below[i] - super[t]; ii < below; ++ii) {
      while (t_index[q] != rows_below[ii]) ++q;
      relative[ii] = q;
    }
    double* target = x.data() + px[t];
    for (; i < below && rows_below[i] < super[t + 1]; ++i) {
      f(i, target + static_cast<size_t>(rows_below[i] - super[t]) * t_rows);
    }
  }
}

// Most supernodes are a few columns wide (KKT matrices: 95 % have at most 4): plain loops, with
// the update computed column by column straight into the ancestors (no packing for a product).
void SparseLdl::Impl::factor_narrow(int s) {
  const int k1 = super[s], nscol = super[s + 1] - k1;
  const int nsrow = pi[s + 1] - pi[s], below = nsrow - nscol;
  double* block = x.data() + px[s];
  for (int j = 0; j < nscol; ++j) {  // left-looking within the supernode, rows j.. of column j
    double* cj = block + static_cast<size_t>(j) * nsrow;
    for (int k = 0; k < j; ++k) {
      const double* ck = block + static_cast<size_t>(k) * nsrow;
      const double w = ck[j] * d[k1 + k];
      for (int i = j; i < nsrow; ++i) cj[i] -= ck[i] * w;
    }
    const double inverse = 1.0 / pivot(cj[j], k1 + j);
    cj[j] = 1.0;
    for (int i = j + 1; i < nsrow; ++i) cj[i] *= inverse;
  }
  if (below == 0) return;
  const double* l21 = block + nscol;  // L21(i, k) = l21[i + k * nsrow]
  double* sum = update.data();
  double w[kNarrow];
  for_each_target_column(s, [&](int jj, double* column) {
    for (int k = 0; k < nscol; ++k) w[k] = l21[jj + static_cast<size_t>(k) * nsrow] * d[k1 + k];
    for (int ii = jj; ii < below; ++ii) sum[ii] = l21[ii] * w[0];
    for (int k = 1; k < nscol; ++k) {
      const double* lk = l21 + static_cast<size_t>(k) * nsrow;
      for (int ii = jj; ii < below; ++ii) sum[ii] += lk[ii] * w[k];
    }
    for (int ii = jj; ii < below; ++ii) column[relative[ii]] -= sum[ii];
  });
}


// Wide supernodes (the relaxed ones near the root are a few hundred columns): the diagonal block
// L11 D11 L11^T = A11 in panels of kPanel columns (each panel column by column, then the rest of
// the block by one product), L21 by a triangular solve, the update C = L21 D11 L21^T by one
// product, then scattered.
void SparseLdl::Impl::factor_wide(int s) {
  const int k1 = super[s], nscol = super[s + 1] - k1;
  const int nsrow = pi[s + 1] - pi[s], below = nsrow - nscol;
  Matrix block(x.data() + px[s], nsrow, nscol, Eigen::OuterStride<>(nsrow));
  for (int p0 = 0; p0 < nscol; p0 += kPanel) {
    const int pb = std::min(kPanel, nscol - p0), p1 = p0 + pb;
    for (int j = p0; j < p1; ++j) {
      const double value = pivot(block(j, j), k1 + j);
      block(j, j) = 1.0;
      const int rest = nscol - j - 1;
      if (rest == 0) continue;
      auto column = block.col(j).segment(j + 1, rest);
      column /= value;
      const int right = p1 - j - 1;  // the panel's columns right of j
      if (right > 0) {
        block.block(j + 1, j + 1, rest, right).noalias() -= column * (column.head(right).transpose() * value);
      }
    }
    const int rest = nscol - p1;
    if (rest == 0) continue;
    Matrix lp(x.data() + px[s] + p1 + static_cast<size_t>(p0) * nsrow, rest, pb, Eigen::OuterStride<>(nsrow));
    Matrix wp(scaled.data(), rest, pb, Eigen::OuterStride<>(rest));
    wp = lp * Eigen::Map<const Eigen::VectorXd>(d.data() + k1 + p0, pb).asDiagonal();
    block.block(p1, p1, rest, rest).triangularView<Eigen::Lower>() -= lp * wp.transpose();
  }
  if (below == 0) return;
  // L21 D11 = A21 L11^-T =: W (kept for the update), then L21 = W D11^-1.
  Matrix l21(x.data() + px[s] + nscol, below, nscol, Eigen::OuterStride<>(nsrow));
  block.topRows(nscol).transpose().triangularView<Eigen::UnitUpper>().solveInPlace<Eigen::OnTheRight>(l21);
  Matrix w(scaled.data(), below, nscol, Eigen::OuterStride<>(below));
  w = l21;
  l21 = l21 * Eigen::Map<const Eigen::VectorXd>(d.data() + k1, nscol).cwiseInverse().asDiagonal();
  Matrix c(update.data(), below, below, Eigen::OuterStride<>(below));
  c.triangularView<Eigen::Lower>() = l21 * w.transpose();
  for_each_target_column(s, [&](int jj, double* column) {
    const double* from = update.data() + static_cast<size_t>(jj) * below;
    for (int ii = jj; ii < below; ++ii) column[relative[ii]] -= from[ii];
  });
}

void SparseLdl::Impl::solve(double* rhs) const {
  double* y = work.data();
  for (int k = 0; k < n; ++k) y[k] = rhs[perm[k]];
  for (int s = 0; s < nsuper; ++s) {  // L y = b
    const int k1 = super[s], nscol = super[s + 1] - k1;
    const int nsrow = pi[s + 1] - pi[s], below = nsrow - nscol;
    ConstMatrix block(x.data() + px[s], nsrow, nscol, Eigen::OuterStride<>(nsrow));
    Eigen::Map<Eigen::VectorXd> ys(y + k1, nscol);
    block.topRows(nscol).triangularView<Eigen::UnitLower>().solveInPlace(ys);
    if (below == 0) continue;
    const int* rows_below = index.data() + pi[s] + nscol;
    Eigen::Map<Eigen::VectorXd> t(gathered.data(), below);
    t.noalias() = block.bottomRows(below) * ys;
    for (int i = 0; i < below; ++i) y[rows_below[i]] -= t[i];
  }
  for (int k = 0; k < n; ++k) y[k] /= d[k];
  for (int s = nsuper - 1; s >= 0; --s) {  // L^T x = y
    const int k1 = super[s], nscol = super[s + 1] - k1;
    const int nsrow = pi[s + 1] - pi[s], below = nsrow - nscol;
    ConstMatrix block(x.data() + px[s], nsrow, nscol, Eigen::OuterStride<>(nsrow));
    Eigen::Map<Eigen::VectorXd> ys(y + k1, nscol);
    if (below > 0) {
      const int* rows_below = index.data() + pi[s] + nscol;
      Eigen::Map<Eigen::VectorXd> t(gathered.data(), below);
      for (int i = 0; i < below; ++i) t[i] = y[rows_below[i]];
      ys.noalias() -= block.bottomRows(below).transpose() * t;
    }
    block.topRows(nscol).transpose().triangularView<Eigen::UnitUpper>().solveInPlace(ys);
  }
  for (int k = 0; k < n; ++k) rhs[perm[k]] = y[k];
}

}  // namespace stride::nlp
