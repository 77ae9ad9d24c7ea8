// `affordbench dataset build` under mpirun (mpi_dataset.cpp; README "Running on a cluster").
// Its own header rather than commands.h, which every command's TU includes.
#pragma once

#include <functional>

#include "affordbench/sim/dataset_builder.h"

namespace affordbench::cli {

// Rank 0 plans the objects; the meshes are loaded and checked, then the objects built, as the
// ranks ask for them (mpi_work.h), each rank writing its objects' files; rank 0 writes the
// manifest. The folder equals a single-process build's.
struct MpiDatasetRequest {
  // Reads the command line's files (--meshes, --protocol) into the build's options. Called on
  // every rank once MPI has started, so that bad input gives one message.
  std::function<DatasetBuildOptions()> options;
  bool quiet = false;
};
int RunMpiDatasetBuild(const MpiDatasetRequest& request);  // the exit code

}  // namespace affordbench::cli
