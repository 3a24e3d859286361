// Test-only reference QP solver: a dense convex QP handed to Ipopt as a TNLP, solved to tight
// tolerances, for checking the whole-body controller's QP solver against an independent method
// (interior point instead of active set). Header-only because the test build globs *_test.cpp.
#pragma once

#include <IpIpoptApplication.hpp>
#include <IpTNLP.hpp>

#include <Eigen/Core>
#include <cassert>

namespace stride::wbc::testing {

struct IpoptQpResult {
  Ipopt::ApplicationReturnStatus status = Ipopt::Internal_Error;
  Eigen::VectorXd x;
  // In the QP solver's convention: H x + g = CE' lambda + CI' mu with mu >= 0.
  Eigen::VectorXd lambda;
  Eigen::VectorXd mu;
  double objective = 0.0;
};

// minimize 1/2 x'Hx + g'x s.t. CE x + ce0 = 0, CI x + ci0 >= 0, as Ipopt's g_L <= c(x) <= g_U.
class QpTnlp : public Ipopt::TNLP {
 public:
  QpTnlp(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::MatrixXd& CE,
         const Eigen::VectorXd& ce0, const Eigen::MatrixXd& CI, const Eigen::VectorXd& ci0,
         IpoptQpResult& out)
      : H_(H), g_(g), C_(CE.rows() + CI.rows(), g.size()), me_(CE.rows()), out_(out) {
    C_ << CE, CI;
    lower_.resize(C_.rows());
    lower_ << -ce0, -ci0;
  }

  bool get_nlp_info(Ipopt::Index& n, Ipopt::Index& m, Ipopt::Index& nnz_jac_g,
                    Ipopt::Index& nnz_h_lag, IndexStyleEnum& index_style) override {
    n = static_cast<Ipopt::Index>(g_.size());
    m = static_cast<Ipopt::Index>(C_.rows());
    nnz_jac_g = n * m;            // dense
    nnz_h_lag = n * (n + 1) / 2;  // lower triangle
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Ipopt::Index n, Ipopt::Number* x_l, Ipopt::Number* x_u, Ipopt::Index m,
                       Ipopt::Number* g_l, Ipopt::Number* g_u) override {
    for (Ipopt::Index i = 0; i < n; ++i) {
      x_l[i] = -2e19;  // below nlp_lower_bound_inf: free
      x_u[i] = 2e19;
    }
    for (Ipopt::Index i = 0; i < m; ++i) {
      g_l[i] = lower_[i];
      g_u[i] = i < me_ ? lower_[i] : 2e19;
    }
    return true;
  }

  bool get_starting_point(Ipopt::Index n, bool init_x, Ipopt::Number* x, bool init_z,
                          Ipopt::Number*, Ipopt::Number*, Ipopt::Index, bool init_lambda,
                          Ipopt::Number*) override {
    assert(init_x && !init_z && !init_lambda);
    for (Ipopt::Index i = 0; i < n; ++i) x[i] = 0.0;
    return true;
  }

  bool eval_f(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Number& obj_value) override {
    const Eigen::Map<const Eigen::VectorXd> xv(x, n);
    obj_value = 0.5 * xv.dot(H_ * xv) + g_.dot(xv);
    return true;
  }

  bool eval_grad_f(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Number* grad) override {
    const Eigen::Map<const Eigen::VectorXd> xv(x, n);
    Eigen::Map<Eigen::VectorXd>(grad, n) = H_ * xv + g_;
    return true;
  }

  bool eval_g(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Index m,
              Ipopt::Number* c) override {
    const Eigen::Map<const Eigen::VectorXd> xv(x, n);
    Eigen::Map<Eigen::VectorXd>(c, m) = C_ * xv;
    return true;
  }

  bool eval_jac_g(Ipopt::Index n, const Ipopt::Number*, bool, Ipopt::Index m, Ipopt::Index,
                  Ipopt::Index* rows, Ipopt::Index* cols, Ipopt::Number* values) override {
    Ipopt::Index k = 0;
    for (Ipopt::Index i = 0; i < m; ++i) {
      for (Ipopt::Index j = 0; j < n; ++j, ++k) {
        if (values == nullptr) {
          rows[k] = i;
          cols[k] = j;
        } else {
          values[k] = C_(i, j);
        }
      }
    }
    return true;
  }

  bool eval_h(Ipopt::Index n, const Ipopt::Number*, bool, Ipopt::Number obj_factor, Ipopt::Index,
              const Ipopt::Number*, bool, Ipopt::Index, Ipopt::Index* rows, Ipopt::Index* cols,
              Ipopt::Number* values) override {
    Ipopt::Index k = 0;
    for (Ipopt::Index i = 0; i < n; ++i) {
      for (Ipopt::Index j = 0; j <= i; ++j, ++k) {
        if (values == nullptr) {
          rows[k] = i;
          cols[k] = j;
        } else {
          values[k] = obj_factor * H_(i, j);  // constraints are linear: no curvature of theirs
        }
      }
    }
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn, Ipopt::Index n, const Ipopt::Number* x,
                         const Ipopt::Number*, const Ipopt::Number*, Ipopt::Index m,
                         const Ipopt::Number*, const Ipopt::Number* lambda, Ipopt::Number obj_value,
                         const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    out_.x = Eigen::Map<const Eigen::VectorXd>(x, n);
    // Ipopt's Lagrangian is f + lambda' c: the QP solver's multipliers are its negatives.
    const Eigen::Map<const Eigen::VectorXd> l(lambda, m);
    out_.lambda = -l.head(me_);
    out_.mu = -l.tail(m - me_);
    out_.objective = obj_value;
  }

 private:
  Eigen::MatrixXd H_;
  Eigen::VectorXd g_;
  Eigen::MatrixXd C_;  // [CE; CI]
  Eigen::VectorXd lower_;
  Eigen::Index me_;
  IpoptQpResult& out_;
};

// One IpoptApplication, set up once and reused for every solve.
class IpoptQpSolver {
 public:
  IpoptQpSolver() : app_(IpoptApplicationFactory()) {
    app_->Options()->SetNumericValue("tol", 1e-10);
    app_->Options()->SetIntegerValue("acceptable_iter", 0);  // no "acceptable" early exit
    app_->Options()->SetStringValue("mu_strategy", "adaptive");
    app_->Options()->SetIntegerValue("print_level", 0);
    app_->Options()->SetStringValue("sb", "yes");  // no banner
    app_->Options()->SetStringValue("hessian_constant", "yes");
    app_->Options()->SetStringValue("jac_c_constant", "yes");
    app_->Options()->SetStringValue("jac_d_constant", "yes");
    app_->Options()->SetIntegerValue("max_iter", 500);
    // Solve the QP as stated: by default Ipopt relaxes every bound by 1e-8, which shifts a
    // constrained optimum (and its objective) by more than the comparison allows.
    app_->Options()->SetNumericValue("bound_relax_factor", 0.0);
    initialized_ = app_->Initialize() == Ipopt::Solve_Succeeded;
  }

  bool initialized() const { return initialized_; }

  IpoptQpResult solve(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::MatrixXd& CE,
                      const Eigen::VectorXd& ce0, const Eigen::MatrixXd& CI,
                      const Eigen::VectorXd& ci0) {
    IpoptQpResult out;
    Ipopt::SmartPtr<Ipopt::TNLP> nlp = new QpTnlp(H, g, CE, ce0, CI, ci0, out);
    out.status = app_->OptimizeTNLP(nlp);
    return out;
  }

 private:
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app_;
  bool initialized_ = false;
};

}  // namespace stride::wbc::testing
