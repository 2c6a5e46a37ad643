//! Reward algebra, the interaction table and value iteration on CPU and GPU backends (issues 3 and 5).
