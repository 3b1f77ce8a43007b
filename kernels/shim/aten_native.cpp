// ATen's native training kernels for cotnav-kernels' LibTorch backend: the convolution
// backward, batch norm in training (forward and backward) and an in-place AdamW step. tch 0.22
// binds none of the backward kernels. Tensors cross as `at::Tensor*`, the representation
// tch's `C_tensor` has; outputs are new heap tensors the Rust side takes ownership of. Every
// function returns nullptr on success, else a malloc'd message (the C++ exception's text).
#include <ATen/ATen.h>
#include <ATen/core/grad_mode.h>
#include <array>
#include <cmath>
#include <cstring>
#include <exception>

namespace {
char* message(const std::exception& e) { return strdup(e.what()); }
}  // namespace

#ifdef COTNAV_LIBTORCH_CUDA
// A function of libtorch_cuda, declared here because its header needs the CUDA toolkit. Taking
// its address keeps libtorch_cuda among the binary's libraries: the linker's --as-needed (rustc's
// default) drops a library nothing refers to, and only loading libtorch_cuda registers ATen's
// CUDA backend, without which LibTorch sees no GPU. tch's own build script asks for
// --no-as-needed, but a build script's link arguments reach only its own crate's binaries.
namespace at::cuda {
int warp_size();
}
#endif

extern "C" {

// The address of a libtorch_cuda function when this shim was built against a LibTorch with
// CUDA kernels, else nullptr.
void* cotnav_cuda_anchor() {
#ifdef COTNAV_LIBTORCH_CUDA
  return reinterpret_cast<void*>(&at::cuda::warp_size);
#else
  return nullptr;
#endif
}

char* cotnav_convolution_backward(const at::Tensor* grad_output, const at::Tensor* input,
                                  const at::Tensor* weight, const int64_t* stride,
                                  const int64_t* padding, const int64_t* dilation,
                                  int64_t groups, int want_input, int want_weight,
                                  at::Tensor** grad_input, at::Tensor** grad_weight) {
  try {
    std::array<bool, 3> mask = {want_input != 0, want_weight != 0, false};
    std::array<int64_t, 2> no_output_padding = {0, 0};
    auto grads = at::convolution_backward(
        *grad_output, *input, *weight, std::nullopt, at::IntArrayRef(stride, 2),
        at::IntArrayRef(padding, 2), at::IntArrayRef(dilation, 2), false,
        at::IntArrayRef(no_output_padding), groups, mask);
    if (want_input) *grad_input = new at::Tensor(std::get<0>(grads));
    if (want_weight) *grad_weight = new at::Tensor(std::get<1>(grads));
    return nullptr;
  } catch (const std::exception& e) {
    return message(e);
  }
}

char* cotnav_batch_norm_train(const at::Tensor* input, const at::Tensor* gamma,
                              const at::Tensor* beta, double eps, at::Tensor** output,
                              at::Tensor** mean, at::Tensor** invstd) {
  try {
    auto result = at::native_batch_norm(*input, *gamma, *beta, std::nullopt, std::nullopt,
                                        true, 0.0, eps);
    *output = new at::Tensor(std::get<0>(result));
    *mean = new at::Tensor(std::get<1>(result));
    *invstd = new at::Tensor(std::get<2>(result));
    return nullptr;
  } catch (const std::exception& e) {
    return message(e);
  }
}

char* cotnav_batch_norm_backward(const at::Tensor* grad_output, const at::Tensor* input,
                                 const at::Tensor* gamma, const at::Tensor* mean,
                                 const at::Tensor* invstd, double eps, at::Tensor** grad_input,
                                 at::Tensor** grad_gamma, at::Tensor** grad_beta) {
  try {
    std::array<bool, 3> mask = {true, true, true};
    auto grads = at::native_batch_norm_backward(*grad_output, *input, *gamma, std::nullopt,
                                                std::nullopt, *mean, *invstd, true, eps, mask);
    *grad_input = new at::Tensor(std::get<0>(grads));
    *grad_gamma = new at::Tensor(std::get<1>(grads));
    *grad_beta = new at::Tensor(std::get<2>(grads));
    return nullptr;
  } catch (const std::exception& e) {
    return message(e);
  }
}

// torch.optim.AdamW's single-tensor step, in place on param, m and v.
char* cotnav_adamw_step(at::Tensor* param, const at::Tensor* grad, at::Tensor* m,
                        at::Tensor* v, double lr, double beta_1, double beta_2, double eps,
                        double weight_decay, int64_t time) {
  try {
    at::NoGradGuard no_grad;
    const double c1 = 1.0 - std::pow(beta_1, static_cast<double>(time));
    const double c2 = 1.0 - std::pow(beta_2, static_cast<double>(time));
    param->mul_(1.0 - lr * weight_decay);
    m->lerp_(*grad, 1.0 - beta_1);
    v->mul_(beta_2).addcmul_(*grad, *grad, 1.0 - beta_2);
    auto denom = (v->sqrt() / std::sqrt(c2)).add_(eps);
    param->addcdiv_(*m, denom, -lr / c1);
    return nullptr;
  } catch (const std::exception& e) {
    return message(e);
  }
}
}
