import torch

# The tests work on small tensors: one thread avoids OpenMP/MKL wake-up stalls when the two cores
# are shared with other work (the suite's own subprocesses, a parallel collector).
torch.set_num_threads(1)
