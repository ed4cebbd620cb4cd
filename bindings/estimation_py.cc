// hrc_cpp._core.estimation: HMMs, work-time classes, the conditional Markov model and
// the online task-process estimator (paper 000 §III.C).
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>
#include <vector>

#include "common/error.h"
#include "estimation/hmm.h"
#include "estimation/markov.h"
#include "estimation/task_process.h"
#include "estimation/work_time.h"

namespace py = pybind11;

namespace hrc::py_bindings {
namespace {

using estimation::CategoricalHmmFilter;
using estimation::ConditionalMarkov;
using estimation::GaussianHmmFilter;
using estimation::Hmm;
using estimation::HmmFilter;
using estimation::TaskEstimate;
using estimation::TaskProcessEstimator;
using estimation::WorkTimeClasses;
using estimation::WorkTimeHmm;

using ConstMatrix = Eigen::Ref<const Eigen::MatrixXd>;
using ConstVector = Eigen::Ref<const Eigen::VectorXd>;
using Release = py::call_guard<py::gil_scoped_release>;

ConditionalMarkov markov_from_array(const py::array& counts, double smoothing) {
  if (counts.ndim() != 4 || counts.shape(1) < 1 || counts.shape(0) != counts.shape(1) + 1 ||
      counts.shape(3) != counts.shape(1)) {
    std::string shape = "(";
    for (py::ssize_t i = 0; i < counts.ndim(); ++i) {
      shape += (i ? ", " : "") + std::to_string(counts.shape(i));
    }
    throw ModelError("ConditionalMarkov: counts has shape " + shape +
                     "), expected (K + 1, K, C, K) [previous (K = none), current, "
                     "work-time class, next]");
  }
  const auto c = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(counts);
  if (!c) throw ModelError("ConditionalMarkov: counts must be a numeric array");
  const int k = static_cast<int>(counts.shape(1));
  const int classes = static_cast<int>(counts.shape(2));
  std::vector<double> flat(c.data(), c.data() + c.size());
  return ConditionalMarkov(k, classes, std::move(flat), smoothing);
}

py::array_t<double> markov_counts(const ConditionalMarkov& m) {
  const py::ssize_t k = m.num_skts(), c = m.num_classes();
  py::array_t<double> out({k + 1, k, c, k});
  std::copy(m.counts().begin(), m.counts().end(), out.mutable_data());
  return out;
}

template <typename Filter, typename Cls>
void bind_filter_common(Cls& cls) {
  cls.def("predict", &Filter::predict,
          "(N) next-state distribution P(state_{t+1} | x_0..x_t); startprob before any "
          "update.")
      .def_property_readonly(
          "state", [](const Filter& f) { return Eigen::VectorXd(f.state()); },
          "(N) current filtered distribution P(state_t | x_0..x_t).")
      .def("log_likelihood", &Filter::log_likelihood,
           "log p(x_0..x_t) of all observations so far [log -]; 0 before any update.")
      .def("reset", &Filter::reset, "Forget all observations.")
      .def("count", &Filter::count, "Number of observations folded in.");
}

}  // namespace

void init_estimation(py::module_ m) {
  py::class_<Hmm>(m, "Hmm",
                  "Discrete-time HMM over N hidden states (start distribution, transition "
                  "matrix). Methods take log_b, a (T, N) array of per-state log emission "
                  "likelihoods, and equal hmmlearn's results on the same model.")
      .def(py::init<const ConstVector&, const ConstMatrix&>(), py::arg("startprob"),
           py::arg("transmat"))
      .def_property_readonly("num_states", &Hmm::num_states)
      .def_property_readonly("startprob", &Hmm::startprob)
      .def_property_readonly("transmat", &Hmm::transmat)
      .def("log_likelihood", &Hmm::log_likelihood, py::arg("log_b"), Release(),
           "log p(x) by the forward algorithm [log -] (= hmmlearn score).")
      .def("viterbi", &Hmm::viterbi, py::arg("log_b"), Release(),
           "(log p(best path, x), (T) states) (= hmmlearn decode).")
      .def("posteriors", &Hmm::posteriors, py::arg("log_b"), Release(),
           "(T, N) P(state_t | x) by forward-backward (= hmmlearn predict_proba).")
      .def("filter", &Hmm::filter, py::arg("log_b"), Release(),
           "(T, N) P(state_t | x_0..x_t), the normalised forward variables.")
      .def("__repr__", &Hmm::to_string);

  auto hmm_filter = py::class_<HmmFilter>(
      m, "HmmFilter", "Online forward filter over per-state log emission likelihoods.");
  hmm_filter.def(py::init<const Hmm&>(), py::arg("model"))
      .def(
          "update",
          [](HmmFilter& f, const ConstVector& log_b_row) {
            return Eigen::VectorXd(f.update(log_b_row));
          },
          py::arg("log_b_row"),
          "Fold in one observation given as (N) log-likelihoods; returns the filtered "
          "distribution.");
  bind_filter_common<HmmFilter>(hmm_filter);

  auto gauss_filter = py::class_<GaussianHmmFilter>(
      m, "GaussianHmmFilter", "Online filter of an HMM with diagonal-Gaussian emissions.");
  gauss_filter
      .def(py::init<const Hmm&, const ConstMatrix&, const ConstMatrix&>(), py::arg("model"),
           py::arg("means"), py::arg("vars"))
      .def(
          "update",
          [](GaussianHmmFilter& f, const ConstVector& x) { return Eigen::VectorXd(f.update(x)); },
          py::arg("x"), "Fold in one observation x (D); returns P(state_t | x_0..x_t).")
      .def(
          "update",
          [](GaussianHmmFilter& f, double x) {
            const Eigen::Matrix<double, 1, 1> v(x);
            return Eigen::VectorXd(f.update(v));
          },
          py::arg("x"), "Fold in one scalar observation of a one-feature model.");
  bind_filter_common<GaussianHmmFilter>(gauss_filter);

  auto cat_filter = py::class_<CategoricalHmmFilter>(
      m, "CategoricalHmmFilter", "Online filter of an HMM with categorical emissions.");
  cat_filter
      .def(py::init<const Hmm&, const ConstMatrix&>(), py::arg("model"),
           py::arg("emissionprob"))
      .def(
          "update",
          [](CategoricalHmmFilter& f, int symbol) { return Eigen::VectorXd(f.update(symbol)); },
          py::arg("symbol"), "Fold in one symbol in [0, M); returns P(state_t | x_0..x_t).");
  bind_filter_common<CategoricalHmmFilter>(cat_filter);

  m.def("gaussian_log_emission", &estimation::gaussian_log_emission, py::arg("X"),
        py::arg("means"), py::arg("vars"), Release(),
        "(T, N) diagonal-Gaussian log densities of X (T, D) under means, vars (N, D) "
        "(= hmmlearn GaussianHMM, covariance_type 'diag').");
  m.def("categorical_log_emission", &estimation::categorical_log_emission, py::arg("X"),
        py::arg("emissionprob"), Release(),
        "(T, N) log emissionprob[:, X] (= hmmlearn CategoricalHMM).");

  py::class_<WorkTimeHmm>(m, "WorkTimeHmm",
                          "Gaussian HMM of log work time [log s] at one SKT.")
      .def(py::init([](const Hmm& hmm, const Eigen::VectorXd& means,
                       const Eigen::VectorXd& vars) {
             WorkTimeHmm w{hmm, means, vars};
             w.validate();
             return w;
           }),
           py::arg("hmm"), py::arg("means"), py::arg("vars"))
      .def_readonly("hmm", &WorkTimeHmm::hmm)
      .def_readonly("means", &WorkTimeHmm::means, "(N) mean log work time [log s].")
      .def_readonly("vars", &WorkTimeHmm::vars, "(N) variance of log work time.")
      .def("validate", &WorkTimeHmm::validate)
      .def("expected_work_time", &WorkTimeHmm::expected_work_time, py::arg("state_dist"),
           "Σ_j p_j exp(μ_j + σ²_j / 2) [s].")
      .def("__repr__", &WorkTimeHmm::to_string);

  py::class_<WorkTimeClasses>(m, "WorkTimeClasses",
                              "Per-SKT work-time class boundaries [s]; the first is the "
                              "human-error threshold (class 0 below it).")
      .def(py::init<std::vector<std::vector<double>>>(), py::arg("edges"))
      .def("classify", &WorkTimeClasses::classify, py::arg("skt"), py::arg("duration_s"))
      .def("threshold", &WorkTimeClasses::threshold, py::arg("skt"))
      .def("num_classes", &WorkTimeClasses::num_classes)
      .def("num_skts", &WorkTimeClasses::num_skts)
      .def_property_readonly("edges", &WorkTimeClasses::edges)
      .def("__repr__", &WorkTimeClasses::to_string);

  py::class_<ConditionalMarkov>(m, "ConditionalMarkov",
                                "Conditional Markov task-process model: counts (K + 1, K, "
                                "C, K) [previous (K = none), current, class, next].")
      .def(py::init<int, int, double>(), py::arg("num_skts"), py::arg("num_classes"),
           py::arg("smoothing") = 1.0)
      .def(py::init(&markov_from_array), py::arg("counts"), py::arg("smoothing") = 1.0)
      .def("add", &ConditionalMarkov::add, py::arg("prev"), py::arg("cur"), py::arg("cls"),
           py::arg("next"))
      .def("fit", &ConditionalMarkov::fit, py::arg("sequences"),
           "Replace the counts by those of work logs: lists of (SKT, class) accesses.")
      .def("next_distribution", &ConditionalMarkov::next_distribution, py::arg("cur"),
           py::arg("prev"), py::arg("cls"))
      .def("count", &ConditionalMarkov::count, py::arg("prev"), py::arg("cur"),
           py::arg("cls"), py::arg("next"))
      .def_property_readonly("counts", &markov_counts, "(K + 1, K, C, K) counts (a copy).")
      .def_property_readonly("num_skts", &ConditionalMarkov::num_skts)
      .def_property_readonly("num_classes", &ConditionalMarkov::num_classes)
      .def_property_readonly("smoothing", &ConditionalMarkov::smoothing)
      .def("__repr__", &ConditionalMarkov::to_string);

  py::class_<TaskEstimate>(m, "TaskEstimate",
                           "One task-process estimate (fields of hrc.task_estimate_t).")
      .def(py::init<>())
      .def_readwrite("utime", &TaskEstimate::utime, "[us]")
      .def_readwrite("current_skt", &TaskEstimate::current_skt)
      .def_readwrite("previous_skt", &TaskEstimate::previous_skt)
      .def_readwrite("work_time_class", &TaskEstimate::work_time_class)
      .def_readwrite("elapsed_s", &TaskEstimate::elapsed_s, "[s]")
      .def_readwrite("expected_work_time_s", &TaskEstimate::expected_work_time_s, "[s]")
      .def_readwrite("human_error", &TaskEstimate::human_error)
      .def_readwrite("estimated_next_skt", &TaskEstimate::estimated_next_skt)
      .def_readwrite("next_skt_prob", &TaskEstimate::next_skt_prob)
      .def("__repr__", [](const TaskEstimate& e) {
        return "TaskEstimate(utime=" + std::to_string(e.utime) +
               ", current_skt=" + std::to_string(e.current_skt) +
               ", previous_skt=" + std::to_string(e.previous_skt) +
               ", work_time_class=" + std::to_string(e.work_time_class) +
               ", human_error=" + (e.human_error ? "True" : "False") +
               ", estimated_next_skt=" + std::to_string(e.estimated_next_skt) + ")";
      });

  py::class_<TaskProcessEstimator>(
      m, "TaskProcessEstimator",
      "Online task-process estimator driven by SKT enter/exit events (paper 000 §III.C).")
      .def(py::init<ConditionalMarkov, WorkTimeClasses,
                    std::vector<std::optional<WorkTimeHmm>>>(),
           py::arg("markov"), py::arg("classes"), py::arg("work_time_hmms"))
      .def("on_enter", &TaskProcessEstimator::on_enter, py::arg("utime"), py::arg("skt"))
      .def("on_exit", &TaskProcessEstimator::on_exit, py::arg("utime"), py::arg("skt"),
           py::arg("duration_s"))
      .def("estimate", &TaskProcessEstimator::estimate, py::arg("utime"))
      .def("reset", &TaskProcessEstimator::reset)
      .def("expected_work_time", &TaskProcessEstimator::expected_work_time, py::arg("skt"))
      .def_property_readonly("num_skts", &TaskProcessEstimator::num_skts)
      .def_property_readonly("markov", &TaskProcessEstimator::markov)
      .def_property_readonly("classes", &TaskProcessEstimator::classes);
}

}  // namespace hrc::py_bindings
