- !!python/object/new:dmp.srv._LearnDMPFromDemo.LearnDMPFromDemoResponse
  state: []
