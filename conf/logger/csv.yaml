# metrics.csv only (always written); logger=[csv,wandb,tensorboard] adds dashboards
{}
