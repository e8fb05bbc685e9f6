# @package _global_
# No budget preset: a single run keeps whatever train= says. Experiments pick quick or paper.
