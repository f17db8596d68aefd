"""Stand-ins for the ros2cli verbs this project needs on machines without ros2cli: run and topic (list, echo, hz, info)."""
