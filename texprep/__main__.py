from texprep.cli import main

main()
