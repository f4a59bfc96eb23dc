#include "src/prefilter/anisotropic_diffusion.h"

#include <itkCommand.h>
#include <itkCurvatureAnisotropicDiffusionImageFilter.h>
#include <itkGradientAnisotropicDiffusionImageFilter.h>
#include <itkImage.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "src/core/errors.h"
#include "src/core/progress.h"

namespace colonray {

namespace {

using Image = itk::Image<float, 3>;

Image::Pointer to_itk(const Volume& volume) {
  const VolumeGeometry& g = volume.geometry();
  Image::Pointer image = Image::New();
  Image::SizeType size;
  Image::SpacingType spacing;
  Image::PointType origin;
  Image::DirectionType direction;
  for (unsigned a = 0; a < 3; ++a) {
    size[a] = static_cast<Image::SizeValueType>(g.dims[static_cast<int>(a)]);
    spacing[a] = g.spacing[static_cast<int>(a)];
    origin[a] = g.origin[static_cast<int>(a)];
    for (unsigned b = 0; b < 3; ++b) direction[b][a] = g.direction[static_cast<int>(a)][static_cast<int>(b)];
  }
  image->SetRegions(Image::RegionType(size));
  image->SetSpacing(spacing);
  image->SetOrigin(origin);
  image->SetDirection(direction);
  image->Allocate();
  const std::span<const float> samples = volume.samples();
  std::copy(samples.begin(), samples.end(), image->GetBufferPointer());
  return image;
}

// Advances a colonray Progress on every ITK iteration.
class IterationObserver final : public itk::Command {
 public:
  using Self = IterationObserver;
  using Pointer = itk::SmartPointer<Self>;
  itkNewMacro(Self)
  void set_progress(Progress* progress) { progress_ = progress; }
  void Execute(itk::Object* caller, const itk::EventObject& event) override {
    Execute(static_cast<const itk::Object*>(caller), event);
  }
  void Execute(const itk::Object*, const itk::EventObject& event) override {
    if (progress_ && itk::IterationEvent().CheckEvent(&event)) progress_->advance();
  }

 private:
  Progress* progress_ = nullptr;
};

template <typename Filter>
std::vector<float> run(const Image::Pointer& input, const AnisotropicDiffusionParams& p, double time_step,
                       Progress* progress) {
  typename Filter::Pointer filter = Filter::New();
  filter->SetInput(input);
  filter->SetNumberOfIterations(static_cast<unsigned>(p.iterations));
  filter->SetTimeStep(time_step);
  filter->SetConductanceParameter(p.conductance);
  filter->SetUseImageSpacing(true);
  IterationObserver::Pointer observer = IterationObserver::New();
  observer->set_progress(progress);
  filter->AddObserver(itk::IterationEvent(), observer);
  try {
    filter->Update();
  } catch (const itk::ExceptionObject& e) {
    throw InternalError(concat("anisotropic diffusion (ITK): ", e.GetDescription()));
  }
  const Image* out = filter->GetOutput();
  const float* begin = out->GetBufferPointer();
  return std::vector<float>(begin, begin + out->GetBufferedRegion().GetNumberOfPixels());
}

}  // namespace

std::string_view to_string(DiffusionMethod method) {
  return method == DiffusionMethod::kCurvature ? "curvature_anisotropic" : "gradient_anisotropic";
}

double diffusion_time_step(const AnisotropicDiffusionParams& params, const VolumeGeometry& geometry) {
  return params.time_step_mm > 0.0 ? params.time_step_mm : geometry.min_spacing() / 16.0;
}

Volume anisotropic_diffusion(const Volume& volume, const AnisotropicDiffusionParams& params, Progress* progress) {
  if (params.iterations < 1 || params.iterations > 1000) {
    throw InvalidInput(concat("anisotropic diffusion: iterations ", params.iterations, "; expected 1 to 1000"));
  }
  if (!(std::isfinite(params.conductance) && params.conductance > 0.0)) {
    throw InvalidInput(concat("anisotropic diffusion: conductance ", params.conductance,
                              "; expected a finite value > 0 (K relative to the mean gradient magnitude)"));
  }
  if (!(std::isfinite(params.time_step_mm) && params.time_step_mm >= 0.0)) {
    throw InvalidInput(concat("anisotropic diffusion: time step ", params.time_step_mm,
                              "; expected 0 (the stable limit) or a positive value"));
  }
  const VolumeGeometry& g = volume.geometry();
  const double limit = g.min_spacing() / 16.0;
  const double step = diffusion_time_step(params, g);
  if (step > limit * (1.0 + 1e-12)) {
    throw InvalidInput(concat("anisotropic diffusion: time step ", step, " is above the stable limit ", limit,
                              " (min spacing ", g.min_spacing(), " mm / 16)"));
  }
  const Image::Pointer input = to_itk(volume);
  std::vector<float> samples =
      params.method == DiffusionMethod::kCurvature
          ? run<itk::CurvatureAnisotropicDiffusionImageFilter<Image, Image>>(input, params, step, progress)
          : run<itk::GradientAnisotropicDiffusionImageFilter<Image, Image>>(input, params, step, progress);
  return Volume(g, std::move(samples));
}

}  // namespace colonray
