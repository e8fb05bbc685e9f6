# a tensorboard dashboard beside metrics.csv (several: logger=[csv,wandb,tensorboard])
tensorboard: true
