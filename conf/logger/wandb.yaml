# a wandb dashboard beside metrics.csv (several: logger=[csv,wandb,tensorboard])
wandb: true
